"""demcal.dem"""
