"""Mitsuba ``sensor`` plugins of vlcsim (one per module)."""
