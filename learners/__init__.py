"""motorik.learners"""
