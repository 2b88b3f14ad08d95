"""Zenoh transport shared by every service and client: config, sessions, servers, requests."""
