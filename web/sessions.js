// sessions.js — the sessions page: every session the viewer may read, refreshed every 2 s,
// each row updated in place (no layout jumps), newest first.
"use strict";

(() => {
  const REFRESH_MS = 2000;
  const body = document.querySelector("#sessions tbody");
  const rows = new Map();  // session id → {tr, signature, changed}
  let timer = null;

  const COLUMNS = [
    {path: "config.flight_id", text: (s) => starref.get(s, "config.flight_id") || "(none)"},
    {path: "session_id", link: true},
    {path: "state", text: (s) => starref.words(s.state), cls: (s) => "state " + s.state},
    {path: "verdict", text: (s) => (s.verdict === "VERDICT_UNSPECIFIED" ? "—" : starref.words(s.verdict)),
     cls: (s) => "verdict " + s.verdict},
    {path: "observability",
     text: (s) => (s.observability === "OBSERVABILITY_UNSPECIFIED" ? "—" : starref.words(s.observability)),
     cls: (s) => "obs " + s.observability},
    {path: "epochs.paired", text: (s) => Number(starref.get(s, "epochs.paired") || 0).toLocaleString("en-US"),
     num: true},
    {path: "first_epoch_utc", text: (s) => secondsText(s.first_epoch_utc)},
    // The span's end is the value; the text is how long after the start it is.
    {path: "last_epoch_utc", text: (s) => starref.spanText(s.first_epoch_utc, s.last_epoch_utc), num: true},
    {path: "config.created_utc", text: (s) => secondsText(starref.get(s, "config.created_utc"))},
    {path: null},  // last update, seen from here
  ];

  // To the second: the table has to fit a 1280-pixel screen (the session page has the rest).
  const secondsText = (iso) => starref.utcText(iso).replace(/\.\d+$/, "");

  function makeRow(id) {
    const tr = document.createElement("tr");
    tr.setAttribute("data-session-id", id);
    for (const c of COLUMNS) {
      const td = document.createElement("td");
      if (c.num) td.className = "num";
      if (c.link) {
        const a = document.createElement("a");
        a.href = "/sessions/" + encodeURIComponent(id);
        td.appendChild(a);
      }
      tr.appendChild(td);
    }
    return tr;
  }

  function fill(entry, s) {
    const cells = entry.tr.children;
    COLUMNS.forEach((c, i) => {
      if (c.path === null) return;
      const el = c.link ? cells[i].firstChild : cells[i];
      starref.show(el, s, c.path, c.text ? c.text(s) : String(starref.get(s, c.path)));
      if (c.path === "last_epoch_utc") el.title = "last epoch " + starref.utcText(s.last_epoch_utc) + " UTC";
      if (c.cls) el.className = c.cls(s) + (c.num ? " num" : "");
    });
  }

  function ageText(ms) {
    const s = Math.round(ms / 1000);
    return s < 2 ? "just now" : s < 120 ? s + " s ago" : Math.round(s / 60) + " min ago";
  }

  async function listAll() {
    const sessions = [];
    let token = "";
    do {
      const page = await starref.json("/v1/sessions?page_size=1000" +
                                      (token ? "&page_token=" + encodeURIComponent(token) : ""));
      sessions.push(...(page.sessions || []));
      token = page.next_page_token || "";
    } while (token);
    return sessions;
  }

  async function refresh() {
    const status = document.getElementById("connection");
    try {
      const sessions = await listAll();
      const created = (x) => starref.get(x, "config.created_utc") || "";
      sessions.sort((a, b) => created(b).localeCompare(created(a)) ||
                              b.session_id.localeCompare(a.session_id));
      const now = Date.now();
      const seen = new Set();
      sessions.forEach((s, index) => {
        seen.add(s.session_id);
        let entry = rows.get(s.session_id);
        if (!entry) {
          entry = {tr: makeRow(s.session_id), signature: "", changed: now};
          rows.set(s.session_id, entry);
        }
        const signature = JSON.stringify([s.state, s.verdict, s.observability, s.epochs, s.last_epoch_utc]);
        if (signature !== entry.signature) {
          entry.signature = signature;
          entry.changed = now;
          fill(entry, s);
        }
        if (body.children[index] !== entry.tr) body.insertBefore(entry.tr, body.children[index] || null);
      });
      for (const [id, entry] of rows) {
        if (!seen.has(id)) { entry.tr.remove(); rows.delete(id); }
      }
      for (const entry of rows.values()) {
        entry.tr.lastChild.textContent = ageText(now - entry.changed);
      }
      document.getElementById("no-sessions").hidden = sessions.length > 0;
      document.getElementById("sessions-count").textContent = "(" + sessions.length + ")";
      status.textContent = "updated " + new Date(now).toISOString().slice(11, 19) + " UTC";
      status.className = "status ok";
    } catch (e) {
      status.textContent = "cannot list sessions: " + e.message;
      status.className = "status bad";
      if (e.httpStatus === 401) { starref.askForToken(start); return; }
    }
    timer = setTimeout(refresh, REFRESH_MS);
  }

  function start() { clearTimeout(timer); refresh(); }
  start();
})();
