"""demcal.scenes"""
