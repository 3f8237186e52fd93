"""Mitsuba ``integrator`` plugins of vlcsim (one per module)."""
