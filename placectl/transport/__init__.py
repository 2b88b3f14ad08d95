"""Zenoh transport shared by every service and client.

config (build a zenoh.Config, open a session; login, probe, config_values its parts), server (the one
queued-queryable server), request (one request, one reply, typed errors), liveliness (following tokens),
runner (a service process's life), blas (BLAS pinning before numpy; imports nothing).
"""
