"""hil.cli"""
