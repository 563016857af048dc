"""motorik.primitives"""
