// common.js — what both pages share: the token, calls to /v1, the watch as server-sent events,
// and how values are shown (data-field carries the proto JSON path, data-value the value exactly
// as in the JSON, the text is for people).
"use strict";

const starref = (() => {
  const TOKEN_KEY = "starref.token";
  // Okabe–Ito: told apart with every common colour-vision deficiency.
  const AXIS_COLOURS = ["#0072B2", "#E69F00", "#009E73"];
  const AXES = ["roll", "pitch", "yaw"];

  function token() { return sessionStorage.getItem(TOKEN_KEY) || ""; }

  function headers(extra) {
    const h = Object.assign({}, extra || {});
    if (token()) h["Authorization"] = "Bearer " + token();
    return h;
  }

  class ApiError extends Error {
    constructor(status, body) {
      super(body && body.message ? body.message : "HTTP " + status);
      this.httpStatus = status;
      this.status = body && body.status ? body.status : "";
    }
  }

  function askForToken(retry) {
    const form = document.getElementById("token-form");
    if (!form) return;
    form.hidden = false;
    const input = document.getElementById("token-input");
    form.onsubmit = (event) => {
      event.preventDefault();
      sessionStorage.setItem(TOKEN_KEY, input.value.trim());
      form.hidden = true;
      retry();
    };
  }

  async function api(path, options) {
    const o = Object.assign({}, options || {});
    o.headers = headers(o.headers);
    const res = await fetch(path, o);
    if (!res.ok) {
      let body = null;
      try { body = await res.json(); } catch (e) { body = null; }
      throw new ApiError(res.status, body);
    }
    return res;
  }
  // Proto3 JSON parsed, with each number's text as the server wrote it kept beside it (JSON.parse
  // source text access): data-value shows "2.8e-05", not JavaScript's "0.000028".
  const rawNumbers = new WeakMap();  // holder object → {key: source text}
  function parse(text) {
    return JSON.parse(text, function (key, value, context) {
      if (typeof value === "number" && context && typeof context.source === "string") {
        let texts = rawNumbers.get(this);
        if (!texts) rawNumbers.set(this, (texts = {}));
        texts[key] = context.source;
      }
      return value;
    });
  }
  async function json(path, options) { return parse(await (await api(path, options)).text()); }

  // The value at `path` of `root` as its JSON text: a number as written, a string or an enum's
  // name as it is, anything else as JSON.
  function rawAt(root, path) {
    const parts = path.split(".");
    const last = parts.pop();
    const holder = parts.length ? get(root, parts.join(".")) : root;
    if (holder === undefined || holder === null) return undefined;
    const value = holder[last];
    if (value === undefined || value === null) return undefined;
    if (typeof value === "number") {
      const texts = rawNumbers.get(holder);
      return texts && texts[last] !== undefined ? texts[last] : String(value);
    }
    return typeof value === "object" ? JSON.stringify(value) : String(value);
  }

  // WatchSession as server-sent events, read with fetch so that the token goes in a header
  // (EventSource cannot send one). `onEstimate` for each RunningEstimate; the stream is closed
  // after the final one, and never reopened then; a broken stream is reopened after `retryMs`.
  function watch(sessionId, onEstimate, onState) {
    const controller = new AbortController();
    let ended = false;
    let retryMs = 1000;
    async function run() {
      while (!ended) {
        try {
          const res = await api("/v1/sessions/" + encodeURIComponent(sessionId) + "/watch",
                                {headers: {"Accept": "text/event-stream"}, signal: controller.signal});
          onState("live");
          retryMs = 1000;
          const reader = res.body.getReader();
          const decoder = new TextDecoder();
          let buffer = "";
          let event = {data: [], type: "message"};
          for (;;) {
            const {value, done} = await reader.read();
            if (done) break;
            buffer += decoder.decode(value, {stream: true});
            let nl;
            while ((nl = buffer.indexOf("\n")) >= 0) {
              const line = buffer.slice(0, nl).replace(/\r$/, "");
              buffer = buffer.slice(nl + 1);
              if (line === "") {
                if (event.data.length) dispatch(event);
                event = {data: [], type: "message"};
              } else if (line.startsWith("data:")) {
                event.data.push(line.slice(5).replace(/^ /, ""));
              } else if (line.startsWith("event:")) {
                event.type = line.slice(6).trim();
              }
            }
            if (ended) { controller.abort(); return; }
          }
          if (ended) return;
          onState("reconnecting");
        } catch (e) {
          if (ended) return;
          if (e instanceof ApiError && e.httpStatus === 404) {
            ended = true;
            onState("gone", e.message);
            return;
          }
          if (e instanceof ApiError && e.httpStatus === 403) {
            ended = true;
            onState("forbidden", e.message);
            return;
          }
          if (e instanceof ApiError && e.httpStatus === 401) { ended = true; onState("token"); return; }
          onState("reconnecting", e.message);
        }
        await new Promise((r) => setTimeout(r, retryMs));
        retryMs = Math.min(retryMs * 2, 15000);
      }
    }
    function dispatch(event) {
      const text = event.data.join("\n");
      if (event.type === "error") {
        let body = {};
        try { body = JSON.parse(text); } catch (e) { body = {message: text}; }
        onState("reconnecting", body.message || "");
        return;
      }
      const estimate = parse(text);
      onEstimate(estimate);
      if (estimate.final) {
        ended = true;
        controller.abort();
        onState("final");
      }
    }
    run();
    return {close() { ended = true; controller.abort(); }};
  }

  // A field of a proto JSON object by its path ("ame_after_deg.yaw.std").
  function get(obj, path) {
    let v = obj;
    for (const part of path.split(".")) {
      if (v === undefined || v === null) return undefined;
      v = v[part];
    }
    return v;
  }

  // Decimals a value with uncertainty `sigma` warrants: down to a tenth of σ.
  function decimalsFor(sigma, fallback) {
    if (!(sigma > 0) || !isFinite(sigma)) return fallback;
    return Math.max(0, Math.min(9, Math.ceil(-Math.log10(sigma)) + 1));
  }
  function arcsecText(deg) {
    if (deg === undefined || deg === null) return "—";
    const a = deg * 3600;
    const abs = Math.abs(a);
    return a.toFixed(abs >= 100 ? 0 : abs >= 10 ? 1 : abs >= 1 ? 2 : 3);
  }
  const words = (name) => (name || "").replace(/^(VERDICT|OBSERVABILITY|SESSION_STATE|TIME_SCALE|FRAME_MODEL|ESTIMATION_METHOD)_/, "")
                                     .replace(/_/g, " ");

  // Shows the value at `path` of the message `root` in `el`: data-value as in the JSON, the text
  // `text` for people ("—" when the message does not have the value).
  function show(el, root, path, text) {
    if (!el) return;
    el.setAttribute("data-field", path);
    const raw = root === undefined ? undefined : rawAt(root, path);
    if (raw === undefined) {
      el.removeAttribute("data-value");
      el.textContent = "—";
      return;
    }
    el.setAttribute("data-value", raw);
    el.textContent = text;
  }
  function showIn(root, path, text) {
    document.querySelectorAll('[data-field="' + path + '"]').forEach((el) => show(el, root, path, text));
  }

  function spanText(firstUtc, lastUtc) {
    if (!firstUtc || !lastUtc) return "—";
    const s = (Date.parse(lastUtc) - Date.parse(firstUtc)) / 1000;
    if (!isFinite(s)) return "—";
    if (s < 60) return s.toFixed(1) + " s";
    const whole = Math.round(s);
    const h = Math.floor(whole / 3600), m = Math.floor((whole % 3600) / 60), sec = whole % 60;
    return (h ? h + " h " : "") + m + " min " + sec + " s";
  }
  // "2019-08-20T20:00:00.003100000Z" → "2019-08-20 20:00:00.003" (milliseconds are enough to read).
  const utcText = (iso) => (iso ? iso.replace("T", " ").replace(/(\.\d{3})\d*/, "$1").replace("Z", "") : "—");

  return {AXES, AXIS_COLOURS, ApiError, api, json, parse, watch, get, decimalsFor, arcsecText, words, show, showIn,
          spanText, utcText, askForToken};
})();
