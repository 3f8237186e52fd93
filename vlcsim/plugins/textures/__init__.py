"""Mitsuba ``texture`` plugins of vlcsim (one per module)."""
