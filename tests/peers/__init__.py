"""Loopback peers that speak the real drones' protocols, for the backend tests."""
