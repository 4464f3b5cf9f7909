"""starref: the INS attitude assessment service from Python.

    import numpy as np, starref
    with starref.Client("127.0.0.1:50051") as client:
        summary = client.submit(ihdst, ins, flight_id="F-042")
    print(summary["installation_error_deg"], summary["verdict"])

`ihdst` and `ins` are mappings from the API's column names to 1-D numpy arrays (or pandas
DataFrames with those columns). Frames, units and conventions are those of the API
(docs/design.md): quaternions Hamilton scalar first, `q_is` the star tracker s relative to the
inertial frame i (GCRS axes), `q_ng` the INS body g relative to the INS's navigation frame n'
(North-East-Down), Euler angles Z-Y-X in degrees, times int64 nanoseconds since the epoch of the
session's time scale. Every failure raises `starref.Error` with the gRPC code and the server's
message.
"""
from starref.client import Client, Error

__all__ = ["Client", "Error"]
