"""V2X for cosim: typed messages, Ed25519 signing, channel model, Zenoh lockstep bus, sources, world model.

This package does not import ``cosim`` or ``controllers``; its outputs are plain data
(msgspec Structs and frozen dataclasses) that the episode loop wires into the scheduler.
"""
