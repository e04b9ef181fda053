"""Gaits: stand, static walk, trot; their schedules, swing profiles, footholds and command envelopes."""
