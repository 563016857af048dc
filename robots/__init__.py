"""motorik.robots"""
