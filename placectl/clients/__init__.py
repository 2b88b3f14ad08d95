"""Clients of the services over Zenoh: the encoder, the sim workers, the gateway."""
