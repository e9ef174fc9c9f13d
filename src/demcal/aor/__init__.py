"""demcal.aor"""
