"""The starref client: sessions, batches streamed with resume, watches, summaries and errors as
numpy arrays. Conventions in the package's docstring (`help(starref)`)."""
import re
import threading
import time
import uuid

import grpc
import numpy as np
from google.protobuf import json_format

from starref.v1 import starref_pb2 as pb
from starref.v1 import starref_pb2_grpc as pb_grpc

# The API's columns (proto field names) and their numpy types.
IHDST_COLUMNS = {"time_ns": np.int64, "q_is_w": np.float64, "q_is_x": np.float64, "q_is_y": np.float64,
                 "q_is_z": np.float64, "valid": np.bool_}
INS_COLUMNS = {"time_ns": np.int64, "lat_deg": np.float64, "lon_deg": np.float64, "alt_m": np.float64,
               "roll_deg": np.float64, "pitch_deg": np.float64, "yaw_deg": np.float64, "q_ng_w": np.float64,
               "q_ng_x": np.float64, "q_ng_y": np.float64, "q_ng_z": np.float64}
ERROR_COLUMNS = [f.name for f in pb.AttitudeErrorColumns.DESCRIPTOR.fields]

TIME_SCALES = {"gps": pb.TIME_SCALE_GPS, "tai": pb.TIME_SCALE_TAI, "utc": pb.TIME_SCALE_UTC, "tt": pb.TIME_SCALE_TT}
FRAME_MODELS = {"iau2006": pb.FRAME_MODEL_IAU2006, "paper": pb.FRAME_MODEL_PAPER}
METHODS = {"mle": pb.ESTIMATION_METHOD_MLE, "cls": pb.ESTIMATION_METHOD_CLS}

# What a retry can outlast: a server restarting or a link broken (UNAVAILABLE), a rate limit
# (RESOURCE_EXHAUSTED, with the time to wait in its message).
RETRYABLE = (grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.RESOURCE_EXHAUSTED)
# Batches sent and not yet acknowledged on a stream, at most.
WINDOW = 64
# ConvertReference takes at most this many samples a call (proto/api_limits.h).
CONVERT_CHUNK = 40000


class Error(Exception):
    """A failure, with the gRPC status code (`code`, a grpc.StatusCode) and the server's message."""

    def __init__(self, code, message):
        super().__init__(f"{message} ({code.name})")
        self.code = code
        self.message = message


def _as_dict(message):
    """A message as the command line prints it: proto3 JSON, proto field names, every field."""
    return json_format.MessageToDict(message, preserving_proto_field_name=True, including_default_value_fields=True)


def _columns(data, names, what):
    """`data` (a mapping or a DataFrame) as {name: 1-D array of its type}, checked."""
    keys = list(data.columns) if hasattr(data, "columns") else list(data.keys())
    unknown = [k for k in keys if k not in names]
    if unknown:
        raise Error(grpc.StatusCode.INVALID_ARGUMENT,
                    f"{what}: unknown column {unknown[0]!r}; the columns are {', '.join(names)}")
    if "time_ns" not in keys:
        raise Error(grpc.StatusCode.INVALID_ARGUMENT, f"{what}: the time_ns column is required")
    out, length = {}, None
    for k in keys:
        values = np.asarray(data[k])
        if values.ndim != 1:
            raise Error(grpc.StatusCode.INVALID_ARGUMENT, f"{what}.{k}: a 1-D array is needed, not shape {values.shape}")
        if k == "time_ns" and not np.issubdtype(values.dtype, np.integer):
            raise Error(grpc.StatusCode.INVALID_ARGUMENT,
                        f"{what}.time_ns: int64 nanoseconds are needed, not {values.dtype} (seconds would lose "
                        "the nanoseconds: multiply by 1e9 and round first)")
        if length is not None and len(values) != length:
            raise Error(grpc.StatusCode.INVALID_ARGUMENT,
                        f"{what}.{k} has {len(values)} values and {what}.time_ns {length}; columns must be equal")
        length = len(values) if length is None else length
        out[k] = values.astype(names[k], copy=False)
    return out


def _fill(columns, message, start, end):
    for k, v in columns.items():
        getattr(message, k).extend(v[start:end].tolist())


class _Batches:
    """The two sample sets merged in time order (INS first on a tie, as the command line does)
    and cut into batches: each holds a slice of each array, so indices map back to the caller's."""

    def __init__(self, ihdst, ins, max_samples, max_span_ns):
        ti, tn = ihdst["time_ns"], ins["time_ns"]
        times = np.concatenate([tn, ti])
        is_ins = np.concatenate([np.ones(len(tn), bool), np.zeros(len(ti), bool)])
        order = np.lexsort((~is_ins, times))
        merged_t, merged_ins = times[order], is_ins[order]
        ins_before = np.concatenate([[0], np.cumsum(merged_ins)])  # INS samples before merged position k
        self.ihdst, self.ins, self.bounds = ihdst, ins, []
        k, n = 0, len(order)
        while k < n:
            end = min(n, k + max_samples)
            if max_span_ns:
                end = min(end, max(k + 1, int(np.searchsorted(merged_t, merged_t[k] + max_span_ns, side="left"))))
            a, b = int(ins_before[k]), int(ins_before[end])
            self.bounds.append(((k - a, end - b), (a, b), int(merged_t[k])))
            k = end

    def __len__(self):
        return len(self.bounds)

    def batch(self, sequence):
        (i0, i1), (n0, n1), _ = self.bounds[sequence - 1]
        b = pb.SampleBatch(sequence=sequence)
        if i1 > i0:
            _fill(self.ihdst, b.ihdst, i0, i1)
        if n1 > n0:
            _fill(self.ins, b.ins, n0, n1)
        return b

    def first_time_ns(self, sequence):
        return self.bounds[sequence - 1][2]

    def explain(self, sequence, message):
        """The server's message with the batch's index `ihdst[i]` / `ins[i]` as the caller's."""
        (i0, i1), (n0, n1), _ = self.bounds[sequence - 1]

        def absolute(m):
            offset = i0 if m.group(1) == "ihdst" else n0
            return f"{m.group(1)}[{offset + int(m.group(2))}]"
        mapped = re.sub(r"\b(ihdst|ins)\[(\d+)\]", absolute, message)
        return (f"{mapped} (batch {sequence}: ihdst[{i0}:{i1}] and ins[{n0}:{n1}] of the arrays given; indices "
                "above are of those arrays)")


def _retry_wait(error, attempt):
    """Seconds to wait before retrying `error`: the server's hint when it gives one."""
    m = re.search(r"retry in ([0-9.]+) ?s", error.details() or "")
    return float(m.group(1)) if m else min(5.0, 0.2 * 2 ** attempt)


class Client:
    """A connection to starref-server at `address` ("HOST:PORT").

    token: the bearer token (a server with --tokens); ca: path of the PEM CA of the server's
    certificate (with it, TLS); cert, key: paths of a PEM client certificate and key (mTLS).
    retry_for: seconds a call or a stream rides through a server restart or a broken link.
    call_timeout: seconds each unary call may take (finalize: ten times that).
    Use it in a `with` block, or call close().
    """

    def __init__(self, address, *, token=None, ca=None, cert=None, key=None, retry_for=60.0, call_timeout=60.0):
        if ca is not None:
            read = lambda path: open(path, "rb").read() if path else None  # noqa: E731
            credentials = grpc.ssl_channel_credentials(root_certificates=read(ca), private_key=read(key),
                                                       certificate_chain=read(cert))
            self._channel = grpc.secure_channel(address, credentials)
        elif cert or key:
            raise Error(grpc.StatusCode.INVALID_ARGUMENT, "cert and key need ca (the client certificate is for TLS)")
        else:
            self._channel = grpc.insecure_channel(address)
        self._stub = pb_grpc.StarrefServiceStub(self._channel)
        self._metadata = (("authorization", "Bearer " + token),) if token else ()
        self.retry_for, self.call_timeout = retry_for, call_timeout

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        self._channel.close()

    # ---- unary calls -------------------------------------------------------------------------
    def _call(self, name, request, timeout=None):
        method = getattr(self._stub, name)
        deadline = time.monotonic() + self.retry_for
        attempt = 0
        while True:
            try:
                return method(request, metadata=self._metadata, timeout=timeout or self.call_timeout)
            except grpc.RpcError as e:
                if e.code() in RETRYABLE and time.monotonic() < deadline:
                    time.sleep(_retry_wait(e, attempt))
                    attempt += 1
                    continue
                raise Error(e.code(), f"{name}: {e.details()}") from None

    def create_session(self, flight_id=None, *, time_scale="gps", frame_model="iau2006", eop=None, noise=None,
                       estimate_time_offset=False, method="mle", time_offset_s=0.0, readers=(),
                       estimate_every_batches=0, request_id=None):
        """A new session; its description (a dict of `Session`).

        time_scale: of every time_ns sent, "gps" | "tai" | "utc" | "tt".
        frame_model: inertial to Earth, "iau2006" (IAU 2006/2000A with polar motion) | "paper".
        eop: the session's Earth orientation as the proto's EarthOrientationConfig in JSON form, e.g.
            {"rows": [{"mjd": 58715, "ut1_minus_utc_s": -0.1757, "xp_arcsec": 0.2, "yp_arcsec": 0.4}]}
            or {"dut1_s": -0.18}; None: the server's table (--eop).
        noise: 1σ noise, {"ihdst_cross_arcsec", "ihdst_about_arcsec", "ins_roll_deg", "ins_pitch_deg",
            "ins_yaw_deg"}; missing or 0: the defaults (1″, 10″, 0.01°).
        estimate_time_offset: estimate the INS clock offset τ (s) too; time_offset_s: the offset applied.
        method: "mle" | "cls". readers: principals who may also read and watch the session.
        """
        for value, table, what in ((time_scale, TIME_SCALES, "time_scale"), (frame_model, FRAME_MODELS, "frame_model"),
                                   (method, METHODS, "method")):
            if value not in table:
                raise Error(grpc.StatusCode.INVALID_ARGUMENT, f"{what} = {value!r}; must be one of {', '.join(table)}")
        config = pb.SessionConfig(flight_id=flight_id or "", time_scale=TIME_SCALES[time_scale],
                                  frame_model=FRAME_MODELS[frame_model],
                                  estimate_every_batches=estimate_every_batches, readers=list(readers))
        config.estimator.method = METHODS[method]
        config.estimator.estimate_time_offset = estimate_time_offset
        config.estimator.time_offset_s = time_offset_s
        try:
            if eop is not None:
                json_format.ParseDict(eop, config.earth_orientation)
            if noise is not None:
                json_format.ParseDict(noise, config.noise)
        except json_format.ParseError as e:
            raise Error(grpc.StatusCode.INVALID_ARGUMENT, f"eop or noise: {e}") from None
        request = pb.CreateSessionRequest(config=config, request_id=request_id or uuid.uuid4().hex)
        return _as_dict(self._call("CreateSession", request).session)

    def session(self, session_id):
        """One session's description (a dict of `Session`)."""
        return _as_dict(self._call("GetSession", pb.GetSessionRequest(session_id=session_id)).session)

    def sessions(self):
        """Every session this principal may read, as dicts of `Session`."""
        out, token = [], ""
        while True:
            page = self._call("ListSessions", pb.ListSessionsRequest(page_size=1000, page_token=token))
            out += [_as_dict(s) for s in page.sessions]
            token = page.next_page_token
            if not token:
                return out

    def delete(self, session_id):
        self._call("DeleteSession", pb.DeleteSessionRequest(session_id=session_id))

    def finalize(self, session_id):
        """Ends the session's ingest; its summary (the command line's summary JSON, as a dict)."""
        request = pb.FinalizeSessionRequest(session_id=session_id)
        return _as_dict(self._call("FinalizeSession", request, timeout=10 * self.call_timeout).summary)

    def summary(self, session_id):
        """A finalised session's summary, as a dict."""
        return _as_dict(self._call("GetSummary", pb.GetSummaryRequest(session_id=session_id)).summary)

    # ---- streams -----------------------------------------------------------------------------
    def stream(self, session_id, ihdst, ins, *, batch_samples=250, batch_seconds=1.0, rate=0.0, stream_id=""):
        """Sends the samples to a session, yielding each running estimate (a dict of
        `RunningEstimate`) as it comes; returns once every batch is acknowledged (durable).

        ihdst: {"time_ns", "q_is_w", "q_is_x", "q_is_y", "q_is_z"[, "valid"]}; ins: {"time_ns",
        "lat_deg", "lon_deg", "alt_m", and "roll_deg", "pitch_deg", "yaw_deg" or "q_ng_w" … "q_ng_z"}
        (mappings of 1-D arrays, or DataFrames). A batch holds at most `batch_samples` samples and
        `batch_seconds` of flight; `rate` > 0 paces them at that many times real time. A broken
        stream is resumed within `retry_for` from the server's ack (batches it holds are skipped).
        """
        batches = _Batches(_columns(ihdst, IHDST_COLUMNS, "ihdst"), _columns(ins, INS_COLUMNS, "ins"),
                           batch_samples, int(batch_seconds * 1e9) if batch_seconds else 0)
        return self._stream(session_id, batches, rate, stream_id)

    def _stream(self, session_id, batches, rate, stream_id):
        total = len(batches)
        acked = 0
        last_progress = time.monotonic()
        attempt = 0
        while acked < total:
            state = {"acked": acked, "opened": False}
            cv = threading.Condition()
            started = time.monotonic()

            def requests():
                yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=session_id, stream_id=stream_id))
                with cv:
                    while not state["opened"]:
                        if not cv.wait(timeout=self.retry_for + 30):
                            return
                    first = state["acked"] + 1
                for seq in range(first, total + 1):
                    with cv:
                        while seq - state["acked"] > WINDOW and not state.get("done"):
                            cv.wait(timeout=1)
                        if state.get("done"):
                            return
                    if rate > 0:
                        due = started + (batches.first_time_ns(seq) - batches.first_time_ns(first)) / 1e9 / rate
                        time.sleep(max(0.0, due - time.monotonic()))
                    yield pb.StreamSamplesRequest(batch=batches.batch(seq))

            call = self._stub.StreamSamples(requests(), metadata=self._metadata)
            try:
                for response in call:
                    kind = response.WhichOneof("kind")
                    if kind == "ack":
                        with cv:
                            state["acked"] = response.ack.highest_sequence
                            state["opened"] = True
                            cv.notify_all()
                        if response.ack.highest_sequence > acked:
                            acked = response.ack.highest_sequence
                            last_progress, attempt = time.monotonic(), 0
                        if acked >= total:
                            call.cancel()
                            break
                    elif kind == "estimate":
                        yield _as_dict(response.estimate)
            except grpc.RpcError as e:
                with cv:
                    state["done"] = True
                    cv.notify_all()
                if e.code() == grpc.StatusCode.CANCELLED and acked >= total:
                    break
                if e.code() in RETRYABLE and time.monotonic() - last_progress < self.retry_for:
                    time.sleep(_retry_wait(e, attempt))
                    attempt += 1
                    continue
                failed = min(total, acked + 1)
                raise Error(e.code(), "StreamSamples: " + batches.explain(failed, e.details() or "")) from None
            finally:
                with cv:
                    state["done"] = True
                    cv.notify_all()

    def submit(self, ihdst, ins, *, flight_id=None, batch_samples=2000, **config):
        """The whole assessment of a recorded flight: creates a session (options as
        create_session), streams the samples, finalises it and returns the summary (a dict with the
        keys of the command line's summary JSON). A submit that fails before it finalises deletes
        the session it created."""
        session_id = self.create_session(flight_id, **config)["session_id"]
        try:
            for _ in self.stream(session_id, ihdst, ins, batch_samples=batch_samples, batch_seconds=0):
                pass
            return self.finalize(session_id)
        except BaseException:
            try:
                self.delete(session_id)
            except Error:
                pass
            raise

    def watch(self, session_id):
        """Each running estimate of the session as it comes (dicts of `RunningEstimate`), the
        latest at once, until the final one (`final` True) after finalisation. Rides through
        server restarts within `retry_for`; a deleted session raises Error(NOT_FOUND)."""
        last_progress, attempt = time.monotonic(), 0
        while True:
            try:
                for estimate in self._stub.WatchSession(pb.WatchSessionRequest(session_id=session_id),
                                                        metadata=self._metadata):
                    last_progress, attempt = time.monotonic(), 0
                    yield _as_dict(estimate)
                    if estimate.final:
                        return
                return
            except grpc.RpcError as e:
                if e.code() in RETRYABLE and time.monotonic() - last_progress < self.retry_for:
                    time.sleep(_retry_wait(e, attempt))
                    attempt += 1
                    continue
                raise Error(e.code(), f"WatchSession: {e.details()}") from None

    # ---- columns -----------------------------------------------------------------------------
    def attitude_errors(self, session_id, *, max_points=0):
        """A finalised session's per-epoch errors as numpy arrays, the `AttitudeErrorColumns`:
        time_ns (int64, the session's scale), before_/after_ roll, pitch, yaw (deg, Euler
        differences), before_/after_ rx, ry, rz (deg, rotation vectors), outlier (bool).
        max_points > 0: at most that many epochs, evenly spaced."""
        pages = {name: [] for name in ERROR_COLUMNS}
        try:
            for page in self._stub.ListAttitudeErrors(
                    pb.ListAttitudeErrorsRequest(session_id=session_id, page_size=30000, max_points=max_points),
                    metadata=self._metadata):
                for name in ERROR_COLUMNS:
                    pages[name].append(getattr(page.errors, name))
        except grpc.RpcError as e:
            raise Error(e.code(), f"ListAttitudeErrors: {e.details()}") from None
        types = {"time_ns": np.int64, "outlier": np.bool_}
        return {name: np.array([v for p in pages[name] for v in p], dtype=types.get(name, np.float64))
                for name in ERROR_COLUMNS}

    def convert_reference(self, time_ns, lat_deg, lon_deg, alt_m, *, q_is=None, time_scale="gps",
                          frame_model="iau2006", eop=None):
        """The navigation frame's attitude at each sample: q_ni (i relative to NED n, w >= 0), and,
        with q_is (an (N, 4) array w, x, y, z of the tracker s relative to i), q_ns and its Z-Y-X
        Euler angles (deg). Positions geodetic WGS-84 (deg, m); times int64 ns of `time_scale`.
        Returns a dict of numpy arrays (`ConvertReferenceResponse`'s columns) and its warnings."""
        time_ns = np.asarray(time_ns)
        if not np.issubdtype(time_ns.dtype, np.integer):
            raise Error(grpc.StatusCode.INVALID_ARGUMENT, f"time_ns: int64 nanoseconds are needed, not {time_ns.dtype}")
        columns = [np.asarray(c, dtype=np.float64) for c in (lat_deg, lon_deg, alt_m)]
        q = None if q_is is None else np.asarray(q_is, dtype=np.float64).reshape(-1, 4)
        n = len(time_ns)
        if any(len(c) != n for c in columns) or (q is not None and len(q) != n):
            raise Error(grpc.StatusCode.INVALID_ARGUMENT, "time_ns, lat_deg, lon_deg, alt_m (and q_is) must be as long")
        names = [f.name for f in pb.ConvertReferenceResponse.DESCRIPTOR.fields if f.name != "warnings"]
        out, warnings = {name: [] for name in names}, []
        for start in range(0, n, CONVERT_CHUNK):
            end = min(n, start + CONVERT_CHUNK)
            request = pb.ConvertReferenceRequest(time_scale=TIME_SCALES[time_scale],
                                                 frame_model=FRAME_MODELS[frame_model])
            if eop is not None:
                json_format.ParseDict(eop, request.earth_orientation)
            request.time_ns.extend(time_ns[start:end].tolist())
            request.lat_deg.extend(columns[0][start:end].tolist())
            request.lon_deg.extend(columns[1][start:end].tolist())
            request.alt_m.extend(columns[2][start:end].tolist())
            if q is not None:
                for k, name in enumerate(("q_is_w", "q_is_x", "q_is_y", "q_is_z")):
                    getattr(request, name).extend(q[start:end, k].tolist())
            response = self._call("ConvertReference", request)
            for name in names:
                out[name].extend(getattr(response, name))
            warnings += [w for w in response.warnings if w not in warnings]
        result = {name: np.array(v, dtype=np.float64) for name, v in out.items() if v}
        result["warnings"] = warnings
        return result
