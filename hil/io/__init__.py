"""hil.io"""
