"""hil.rt"""
