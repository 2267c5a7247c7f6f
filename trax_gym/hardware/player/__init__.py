"""The Player network protocol: the chair's hardware backend and a Player server for the simulator.

(Layers described once the server and the client exist.)
"""
