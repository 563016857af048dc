"""motorik.tasks"""
