"""Gait, swing legs, stance-force QP, HA-Teacher, HP-Student and the coordinator."""
