"""motorik.runtime"""
