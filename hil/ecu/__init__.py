"""hil.ecu"""
