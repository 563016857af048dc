"""motorik.learners.studies"""
