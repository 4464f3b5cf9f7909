// session.js — one session: live while it is ACTIVE (the estimate converging, what motion is
// missing, the recent errors), the report once it is FINALIZED (the paper's figures, the tables,
// provenance), and the same report from the data a `starref report` file carries inline.
"use strict";

(() => {
  const MAX_POINTS = 10000;          // errors drawn in the report (evenly spaced beyond)
  const RECENT_POINTS = 3000;        // the live trace's window
  const CONVERGENCE_POINTS = 5000;   // running estimates kept for the convergence charts
  const REDRAW_MS = 1000;            // live charts are redrawn at most this often (the numbers at once)
  const page = {session: null, firstUtc: "", firstNs: null, graphs: {}, convergenceX: [], convergenceY: [],
                recent: [], redrawPending: false, watch: null, reportShown: false};
  page.shown = [];
  window.starrefCharts = page.graphs;  // for tests and the curious: name → Dygraph
  window.starrefShown = page.shown;    // [highest_sequence, Date.now()] of each estimate shown

  const $ = (id) => document.getElementById(id);
  const fixed = (v, d) => (v === undefined || v === null ? "—" : Number(v).toFixed(d));

  function setStatus(text, cls) {
    const el = $("connection");
    el.textContent = text;
    el.className = "status " + (cls || "");
  }
  function showError(text) {
    const el = $("page-error");
    el.textContent = text;
    el.hidden = !text;
  }

  // ---- values -------------------------------------------------------------------------------
  // Each value shown with starref.show(element, message, path, text): data-value is the
  // message's JSON text at `path`; `undefined` as the message when there is nothing to show.
  const present = (a, path, empty) => (starref.get(a, path) !== undefined && starref.get(a, path) !== empty ? a : undefined);

  function showAngles(a, block, sigmaBlock) {
    for (const axis of starref.AXES) {
      const value = starref.get(a, block + "." + axis);
      const sigma = starref.get(a, sigmaBlock + "." + axis);
      starref.showIn(a, block + "." + axis, fixed(value, starref.decimalsFor(sigma, 6)));
      starref.showIn(a, sigmaBlock + "." + axis, starref.arcsecText(sigma));
    }
  }

  function showList(el, path, items, emptyText) {
    el.setAttribute("data-field", path);
    el.setAttribute("data-value", JSON.stringify(items || []));
    el.replaceChildren();
    const list = items && items.length ? items : [emptyText];
    for (const text of list) {
      const li = document.createElement("li");
      li.textContent = text;
      if (!(items && items.length)) li.className = "none";
      el.appendChild(li);
    }
  }

  // What a RunningEstimate and an AssessmentSummary have in common, shown the same way.
  function showAssessment(a, isSummary) {
    const verdict = present(a, "verdict", "VERDICT_UNSPECIFIED") ? a.verdict : "";
    starref.show($("verdict"), present(a, "verdict", "VERDICT_UNSPECIFIED"), "verdict", starref.words(verdict));
    $("verdict").className = "verdict " + verdict;
    $("verdict-panel").className = "verdict-panel " + verdict;
    showList($("verdict-reasons"), "verdict_reasons", a.verdict_reasons,
             verdict === "VERDICT_OK" ? "every check passed" : "no reasons yet");
    const diagnoses = a.diagnoses || [], segments = a.rejected_segments || [];
    $("diagnosis").hidden = !diagnoses.length;
    showList($("diagnoses"), "diagnoses", diagnoses.map((d) => (d.explains ? "Explains the data: " : "") +
             d.description + (d.fix ? " — rerun with " + d.fix : "")), "");
    $("rejected").hidden = !segments.length;
    showList($("rejected-segments"), "rejected_segments", segments.map((g) =>
             starref.utcText(g.start_utc) + " to " + starref.utcText(g.end_utc) + " UTC: " +
             starref.words(String(g.cause).replace(/^DIAGNOSIS_CAUSE_/, "")) + ", " + g.epochs + " tracker epochs"), "");
    const obs = present(a, "observability", "OBSERVABILITY_UNSPECIFIED") ? a.observability : "";
    starref.show($("observability"), present(a, "observability", "OBSERVABILITY_UNSPECIFIED"), "observability",
                 starref.words(obs));
    $("observability").className = "badge " + obs;
    starref.show($("observability-advice"), present(a, "observability_advice", ""), "observability_advice",
                 "— " + a.observability_advice);
    starref.show($("weakest-direction"), present(a, "weakest_direction", ""), "weakest_direction",
                 a.weakest_direction);
    const ws = a.weakest_direction_sigma_deg;
    starref.show($("weakest-sigma"), a, "weakest_direction_sigma_deg",
                 ws >= 180 ? "unknown (≥ 180°)" : ws >= 0.1 ? fixed(ws, 2) + "°" : starref.arcsecText(ws) + "″");
    showAngles(a, "installation_error_deg", "installation_error_sigma_deg");
    showAngles(a, "misalignment_error_deg", "misalignment_error_sigma_deg");
    starref.show($("time-offset"), a, "time_offset_s", fixed(a.time_offset_s * 1000, 3));
    if (isSummary) {
      starref.show($("time-offset-sigma"), a, "time_offset_sigma_s",
                   a.time_offset_sigma_s === 0 ? "given, not estimated" : fixed(a.time_offset_sigma_s * 1000, 3));
      starref.showIn(a, "fit_dof", String(a.fit_dof));
    }
    // A running estimate counts no outliers (the gate runs on the final pass): not shown as 0.
    for (const k of isSummary ? ["paired", "unpaired", "outliers"] : ["paired", "unpaired"]) {
      starref.showIn(a, "epochs." + k, Number(starref.get(a, "epochs." + k) || 0).toLocaleString("en-US"));
    }
    if (!isSummary) starref.showIn(undefined, "epochs.outliers", "");
    starref.show($("chi2"), a, "fit_chi2_per_dof", fixed(a.fit_chi2_per_dof, 2));
    showList($("warnings"), "warnings", a.warnings, "none");
    showStatistics(a, isSummary);
  }

  const STAT_COLUMNS = ["mean", "std", "rms", "max_abs", "p50_abs", "p95_abs", "p99_abs", "count"];
  function buildStatisticsTable() {
    const body = $("stats-body");
    for (const which of ["ame_before_deg", "ame_after_deg"]) {
      starref.AXES.forEach((axis, i) => {
        const tr = document.createElement("tr");
        const th = document.createElement("th");
        th.textContent = i === 0 ? (which === "ame_before_deg" ? "before compensation" : "after compensation") : "";
        tr.appendChild(th);
        const name = document.createElement("th");
        name.textContent = axis;
        tr.appendChild(name);
        for (const c of STAT_COLUMNS) {
          const td = document.createElement("td");
          td.className = "num";
          td.setAttribute("data-field", which + "." + axis + "." + c);
          td.textContent = "—";
          tr.appendChild(td);
        }
        if (which === "ame_before_deg") tr.className = "report-only";
        body.appendChild(tr);
      });
    }
  }
  function showStatistics(a, isSummary) {
    for (const which of isSummary ? ["ame_before_deg", "ame_after_deg"] : ["ame_after_deg"]) {
      for (const axis of starref.AXES) {
        for (const c of STAT_COLUMNS) {
          const path = which + "." + axis + "." + c;
          const v = starref.get(a, path);
          starref.showIn(a, path, c === "count" ? Number(v || 0).toLocaleString("en-US") : starref.arcsecText(v));
        }
      }
    }
  }

  function showSession(s) {
    page.session = s;
    const flight = starref.get(s, "config.flight_id") || "";
    document.title = "starref — " + (flight || s.session_id || "report");
    $("title").textContent = flight || s.session_id || "offline assessment";
    starref.show($("flight-id"), s, "config.flight_id", flight || "(none)");
    starref.show($("session-id"), present(s, "session_id", ""), "session_id", s.session_id);
    if (!s.session_id) $("session-id").textContent = "offline (starref report)";
    starref.show($("state"), s, "state", starref.words(s.state));
    showSpan(s);
  }
  // `m`: a Session, a RunningEstimate or a summary, each with first_epoch_utc and last_epoch_utc.
  function showSpan(m) {
    if (m.first_epoch_utc) page.firstUtc = m.first_epoch_utc;
    starref.show($("first-epoch"), present(m, "first_epoch_utc", ""), "first_epoch_utc",
                 starref.utcText(m.first_epoch_utc));
    starref.show($("last-epoch"), present(m, "last_epoch_utc", ""), "last_epoch_utc",
                 starref.utcText(m.last_epoch_utc));
    $("span").textContent = starref.spanText(m.first_epoch_utc, m.last_epoch_utc);
  }

  // ---- charts -------------------------------------------------------------------------------
  function utcAt(t) {
    if (!page.firstUtc) return "";
    const ms = Date.parse(page.firstUtc) + t * 1000;
    return isFinite(ms) ? new Date(ms).toISOString().slice(11, 23) + " UTC" : "";
  }
  function timeAxisLabel() {
    return "flight time (s) since " + (page.firstUtc ? starref.utcText(page.firstUtc) + " UTC" : "the first epoch");
  }
  function chart(name, data, options) {
    const el = document.querySelector('[data-chart="' + name + '"]');
    const base = {
      labels: ["t", "roll", "pitch", "yaw"],
      colors: starref.AXIS_COLOURS,
      strokeWidth: 1.2,
      legend: "always",
      labelsSeparateLines: false,
      xlabel: timeAxisLabel(),
      axes: {x: {valueFormatter: (t) => Number(t).toFixed(2) + " s  " + utcAt(t)}},
      gridLineColor: "#d0d0d0",
    };
    if (page.graphs[name]) {
      page.graphs[name].updateOptions(Object.assign({file: data}, options));
    } else {
      page.graphs[name] = new Dygraph(el, data, Object.assign(base, options));
    }
    el.setAttribute("data-points", String(data.length));
    return page.graphs[name];
  }

  const nsSince = (ns) => Number(BigInt(ns) - page.firstNs) / 1e9;

  function histogram(columns, bins) {
    let lo = Infinity, hi = -Infinity;
    for (const c of columns) for (const v of c) { if (v < lo) lo = v; if (v > hi) hi = v; }
    if (!(hi > lo)) { lo -= 1; hi += 1; }
    const width = (hi - lo) / bins;
    const rows = [];
    for (let i = 0; i < bins; ++i) rows.push([lo + (i + 0.5) * width, 0, 0, 0]);
    columns.forEach((c, k) => {
      for (const v of c) rows[Math.min(bins - 1, Math.floor((v - lo) / width))][k + 1] += 1;
    });
    return rows;
  }
  // ±1σ about the mean of each axis (the summary's, over every epoch), dashed in its colour.
  function sigmaMarks(stats, scale) {
    return (canvas, area, g) => {
      starref.AXES.forEach((axis, k) => {
        const s = stats && stats[axis];
        if (!s) return;
        canvas.save();
        canvas.strokeStyle = starref.AXIS_COLOURS[k];
        canvas.setLineDash([6, 4]);
        canvas.lineWidth = 1.5;
        for (const x of [s.mean - s.std, s.mean + s.std]) {
          const px = g.toDomXCoord(x * scale);
          canvas.beginPath();
          canvas.moveTo(px, area.y);
          canvas.lineTo(px, area.y + area.h);
          canvas.stroke();
        }
        canvas.restore();
      });
    };
  }

  // The rejected segments (a frozen logger, runs of outliers), shaded on the charts against time.
  function segmentShading(summary) {
    const segments = summary.rejected_segments || [];
    const ms = (utc) => Date.parse(String(utc).replace(/(\.\d{3})\d*Z$/, "$1Z"));
    return (canvas, area, g) => {
      const first = ms(page.firstUtc);
      canvas.save();
      canvas.fillStyle = "rgba(200, 60, 60, 0.14)";
      for (const s of segments) {
        const a = g.toDomXCoord((ms(s.start_utc) - first) / 1000), b = g.toDomXCoord((ms(s.end_utc) - first) / 1000);
        canvas.fillRect(a, area.y, Math.max(1, b - a), area.h);
      }
      canvas.restore();
    };
  }

  function drawReportCharts(summary, errors, total) {
    const times = errors.time_ns || [];
    if (!times.length) return;
    page.firstNs = BigInt(times[0]);
    const t = times.map(nsSince);
    const series = (prefix, scale) => starref.AXES.map((a) => (errors[prefix + a + "_deg"] || []).map((v) => v * scale));
    const before = series("before_", 1), after = series("after_", 3600);
    const rows = (cols) => t.map((x, i) => [x, cols[0][i], cols[1][i], cols[2][i]]);
    const shade = segmentShading(summary);
    for (const [name, cols, label] of [["errors-before", before, "error before compensation (°)"],
                                        ["errors-after", after, "error after compensation (″)"]]) {
      chart(name, rows(cols), {ylabel: label, underlayCallback: shade});
      document.querySelector('[data-chart="' + name + '"]')
          .setAttribute("data-shaded", String((summary.rejected_segments || []).length));
    }
    const bins = Math.max(20, Math.min(80, Math.round(Math.sqrt(t.length))));
    const histOptions = (unit) => ({labels: ["error", "roll", "pitch", "yaw"], stepPlot: true, fillGraph: true,
                                    fillAlpha: 0.15, xlabel: "error (" + unit + ")", ylabel: "epochs per bin",
                                    axes: {x: {valueFormatter: (v) => Number(v).toPrecision(4) + " " + unit}}});
    chart("histogram-before", histogram(before, bins),
          Object.assign(histOptions("°"), {underlayCallback: sigmaMarks(summary.ame_before_deg, 1)}));
    chart("histogram-after", histogram(after, bins),
          Object.assign(histOptions("″"), {underlayCallback: sigmaMarks(summary.ame_after_deg, 3600)}));
    $("points-note").textContent = t.length < total
        ? "The figures show " + t.length.toLocaleString("en-US") + " of " + total.toLocaleString("en-US") +
          " epochs, evenly spaced; the tables are over every epoch."
        : "The figures show every one of the " + total.toLocaleString("en-US") + " epochs.";
  }

  // The INS's own error: its model, its spread per navigation axis, the specification's result and
  // its Allan deviation (log–log).
  function showInsError(summary) {
    const ins = summary.ins_error || {};
    const w = ins.white_noise_deg || {};
    const fmt = (v, digits) => (v === undefined || v === null) ? "—" : Number(v).toFixed(digits);
    const pm = (v, s, scale, digits) => v === undefined ? "—" :
        fmt(v * scale, digits) + (s === undefined ? "" : " ± " + fmt(s * scale, digits));
    $("ins-error-model").textContent = "Error model: " + (ins.model_used || "none") + " (asked: " +
        (ins.model_requested || "none") + "); white noise " + ["roll", "pitch", "yaw"].map(
            (a) => fmt((w[a] || 0) * 3600, 1) + "″ " + a).join(", ") +
        (ins.block_s ? "; blocks of " + fmt(ins.block_s, 2) + " s" : "");
    const body = $("ins-error-body");
    body.textContent = "";
    for (const axis of ins.navigation_axes || []) {
      const tr = document.createElement("tr");
      tr.setAttribute("data-axis", axis.axis);
      for (const text of [axis.axis.replace("_", " "), fmt((axis.std_deg || 0) * 3600, 2),
                          pm(axis.gm_sigma_deg, axis.gm_sigma_sigma_deg, 3600, 1),
                          pm(axis.gm_tau_s, axis.gm_tau_sigma_s, 1, 0),
                          pm(axis.schuler_amplitude_deg, axis.schuler_amplitude_sigma_deg, 3600, 1)]) {
        const td = document.createElement("td");
        td.textContent = text;
        if (tr.children.length > 0) td.className = "num";
        tr.appendChild(td);
      }
      body.appendChild(tr);
    }
    const spec = ins.spec_results || [];
    $("ins-spec-table").hidden = spec.length === 0;
    const specBody = $("ins-spec-body");
    specBody.textContent = "";
    for (const r of spec) {
      const tr = document.createElement("tr");
      tr.setAttribute("data-axis", r.axis);
      for (const [text, cls] of [[r.axis, ""], [fmt(r.limit_deg, 4), "num"], [fmt(r.measured_deg, 4), "num"],
                                 [r.pass ? "pass" : "fail", r.pass ? "ok" : "bad"],
                                 [fmt(100 * (r.confidence || 0), 1) + "%", "num"]]) {
        const td = document.createElement("td");
        td.textContent = text;
        td.className = cls;
        tr.appendChild(td);
      }
      specBody.appendChild(tr);
    }
    const allan = ins.allan_deviation || {};
    const taus = allan.tau_s || [];
    if (!taus.length) return;
    const rows = taus.map((tau, i) => [tau, (allan.roll_arcsec || [])[i], (allan.pitch_arcsec || [])[i],
                                        (allan.yaw_arcsec || [])[i]]);
    chart("allan", rows, {xlabel: "averaging time (s)", ylabel: "Allan deviation (″)", logscale: true,
                          drawPoints: true, axes: {x: {logscale: true, valueFormatter: (v) => Number(v).toPrecision(3) + " s"}}});
  }

  // Each running estimate's distance from the latest, in arcseconds, with its σ: the estimate
  // converges as the distances and the bands shrink to zero.
  function relativeToLatest(points) {
    const latest = points[points.length - 1];
    return points.map((p) => [p[0]].concat([1, 2, 3].map((k) => [(p[k][0] - latest[k][0]) * 3600, p[k][1] * 3600])));
  }

  function scheduleLiveRedraw() {
    if (page.redrawPending) return;
    page.redrawPending = true;
    setTimeout(() => {
      page.redrawPending = false;
      if (page.convergenceX.length) {
        chart("convergence-x", relativeToLatest(page.convergenceX),
              {errorBars: true, sigma: 1, ylabel: "X − latest X (″)"});
        chart("convergence-y", relativeToLatest(page.convergenceY),
              {errorBars: true, sigma: 1, ylabel: "Y − latest Y (″)"});
      }
      if (page.recent.length) chart("recent-after", page.recent, {ylabel: "error after compensation (″)"});
      for (const name of ["convergence-x", "convergence-y", "recent-after"]) {
        if (page.graphs[name]) page.graphs[name].updateOptions({xlabel: timeAxisLabel()});
      }
    }, REDRAW_MS);
  }

  // ---- live ---------------------------------------------------------------------------------
  function onEstimate(e) {
    if (e.final) return;  // the report follows, from the summary
    showAssessment(e, false);
    showSpan(e);
    // When each estimate was shown (wall clock, ms), for whoever measures the page's delay.
    page.shown.push([Number(e.highest_sequence), Date.now()]);
    if (page.shown.length > 10000) page.shown.splice(0, 5000);
    document.body.setAttribute("data-highest-sequence", String(e.highest_sequence));
    if (e.first_epoch_time_ns !== undefined && page.firstNs === null) page.firstNs = BigInt(e.first_epoch_time_ns);
    if (page.firstNs === null) return;
    const t = nsSince(e.last_epoch_time_ns);
    const point = (block, sigma) => [t].concat(starref.AXES.map((a) => [starref.get(e, block + "." + a),
                                                                       starref.get(e, sigma + "." + a)]));
    const last = page.convergenceX.length ? page.convergenceX[page.convergenceX.length - 1][0] : -Infinity;
    if (t > last) {
      page.convergenceX.push(point("installation_error_deg", "installation_error_sigma_deg"));
      page.convergenceY.push(point("misalignment_error_deg", "misalignment_error_sigma_deg"));
      if (page.convergenceX.length > CONVERGENCE_POINTS) {
        // Keep every other of the older half: the start of the convergence stays in view.
        const thin = (a) => a.filter((_, i) => i >= a.length / 2 || i % 2 === 0);
        page.convergenceX = thin(page.convergenceX);
        page.convergenceY = thin(page.convergenceY);
      }
    }
    const r = e.recent_errors || {};
    const times = r.time_ns || [];
    const lastRecent = page.recent.length ? page.recent[page.recent.length - 1][0] : -Infinity;
    times.forEach((ns, i) => {
      const x = nsSince(ns);
      if (x <= lastRecent) return;
      page.recent.push([x, r.after_roll_deg[i] * 3600, r.after_pitch_deg[i] * 3600, r.after_yaw_deg[i] * 3600]);
    });
    if (page.recent.length > RECENT_POINTS) page.recent.splice(0, page.recent.length - RECENT_POINTS);
    scheduleLiveRedraw();
  }

  // A browser opens at most six HTTP/1.1 connections to one server, and a watch holds one: a
  // hidden tab gives its connection back and takes the watch up again when it is shown (the
  // watch sends the latest estimate at once).
  function pauseWhileHidden(id) {
    document.addEventListener("visibilitychange", () => {
      if (page.reportShown) return;
      if (document.hidden && page.watch) {
        page.watch.close();
        page.watch = null;
        setStatus("paused while hidden", "warn");
      } else if (!document.hidden && !page.watch) {
        startLive(id);
      }
    });
  }

  function startLive(id) {
    document.body.classList.add("live");
    if (!page.pausing) {
      page.pausing = true;
      pauseWhileHidden(id);
    }
    page.watch = starref.watch(id, onEstimate, (state, detail) => {
      if (state === "live") setStatus("live", "ok");
      else if (state === "reconnecting") setStatus("reconnecting…" + (detail ? " (" + detail + ")" : ""), "warn");
      else if (state === "gone") { setStatus("the session is gone", "bad"); showError(detail || ""); }
      else if (state === "token") starref.askForToken(() => startLive(id));
      else if (state === "forbidden") { setStatus("not allowed", "bad"); showError(detail || ""); }
      else if (state === "final") {
        page.watch = null;
        page.finalSeen = true;
        setStatus("finalised", "ok");
        load(id);
      }
    });
  }

  // ---- the report ---------------------------------------------------------------------------
  // Each row one value of the report's data ({session, summary, ...}) by its JSON path; a value
  // the server leaves at 0 means its default, which the text names.
  function provenanceRows(data) {
    const s = data.session || {}, c = s.config || {};
    const e = c.estimator || {}, n = c.noise || {}, v = c.verdict_thresholds || {};
    const orDefault = (x, d, unit) => (x ? String(x) + unit : d + unit + " (default)");
    const words = (name, d) => (!name || /_UNSPECIFIED$/.test(name) ? d + " (default)" : starref.words(name));
    return [
      ["starref version", "session.server_version", s.server_version || "unknown"],
      ["session", "session.session_id", s.session_id || "offline (starref report)"],
      ["owner", "session.config.owner", c.owner || "—"],
      ["created (UTC)", "session.config.created_utc", starref.utcText(c.created_utc)],
      ["time scale of the input", "summary.time_scale", starref.words(data.summary.time_scale)],
      ["frame model", "summary.frame_model", starref.words(data.summary.frame_model)],
      ["Earth orientation", "session.earth_orientation_source", s.earth_orientation_source || "—"],
      ["estimation method", "session.config.estimator.method", words(e.method, "MLE")],
      ["time offset estimated", "session.config.estimator.estimate_time_offset", e.estimate_time_offset ? "yes" : "no"],
      ["INS time offset applied", "session.config.estimator.time_offset_s", String(e.time_offset_s || 0) + " s"],
      ["largest gap to pair across", "session.config.estimator.max_gap_s", orDefault(e.max_gap_s, "0.05", " s")],
      ["outlier gate", "session.config.estimator.outlier_sigma",
       e.outlier_sigma < 0 ? "off" : orDefault(e.outlier_sigma, "5", " σ")],
      ["clock offset search", "session.config.estimator.time_offset_search_s",
       e.time_offset_search_s < 0 ? "off" : "± " + orDefault(e.time_offset_search_s, "1", " s")],
      ["IHDST noise across the boresight", "session.config.noise.ihdst_cross_arcsec",
       orDefault(n.ihdst_cross_arcsec, "1", "″")],
      ["IHDST noise about the boresight", "session.config.noise.ihdst_about_arcsec",
       orDefault(n.ihdst_about_arcsec, "10", "″")],
      ["INS noise, roll", "session.config.noise.ins_roll_deg", orDefault(n.ins_roll_deg, "0.01", "°")],
      ["INS noise, pitch", "session.config.noise.ins_pitch_deg", orDefault(n.ins_pitch_deg, "0.01", "°")],
      ["INS noise, yaw", "session.config.noise.ins_yaw_deg", orDefault(n.ins_yaw_deg, "0.01", "°")],
      ["INS error model", "session.config.estimator.ins_error_model", e.ins_error_model || "auto (default)"],
      ["INS specification", "session.config.ins_spec", c.ins_spec
         ? ["heading " + (c.ins_spec.heading_deg || "—") + "°", "tilt " + (c.ins_spec.tilt_deg || "—") + "°",
            c.ins_spec.level === "INS_SPEC_LEVEL_P95" ? "95%" : "1σ"].join(", ") : "none"],
      ["verdict: largest χ²/dof", "session.config.verdict_thresholds.max_chi2_per_dof",
       orDefault(v.max_chi2_per_dof, "4", "")],
      ["verdict: largest outlier share", "session.config.verdict_thresholds.max_outlier_fraction",
       orDefault(v.max_outlier_fraction, "0.05", "")],
      ["verdict: largest |Y|", "session.config.verdict_thresholds.max_misalignment_deg",
       orDefault(v.max_misalignment_deg, "2", "°")],
      ["verdict: fewest epochs", "session.config.verdict_thresholds.min_epochs",
       orDefault(v.min_epochs, "100", "")],
      ["first paired epoch (UTC)", "summary.first_epoch_utc", starref.utcText(data.summary.first_epoch_utc)],
      ["last paired epoch (UTC)", "summary.last_epoch_utc", starref.utcText(data.summary.last_epoch_utc) + "  (" +
       starref.spanText(data.summary.first_epoch_utc, data.summary.last_epoch_utc) + " after the first)"],
      ["IHDST samples received", "session.ihdst_samples", Number(s.ihdst_samples || 0).toLocaleString("en-US")],
      ["INS samples received", "session.ins_samples", Number(s.ins_samples || 0).toLocaleString("en-US")],
    ];
  }

  function showProvenance(data) {
    const body = document.querySelector("#provenance tbody");
    body.replaceChildren();
    for (const [label, path, text] of provenanceRows(data)) {
      const tr = document.createElement("tr");
      const th = document.createElement("th");
      th.textContent = label;
      const td = document.createElement("td");
      starref.show(td, data, path, text);
      tr.append(th, td);
      body.appendChild(tr);
    }
  }

  function download(name, type, text) {
    const a = document.createElement("a");
    a.href = URL.createObjectURL(new Blob([text], {type}));
    a.download = name;
    document.body.appendChild(a);
    a.click();
    setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
  }

  function showReport(data, offline) {
    page.reportShown = true;
    document.body.classList.remove("live");
    document.body.classList.add("report");
    showSession(data.session || {});
    const summary = data.summary || {};
    showSpan(summary);
    showAssessment(summary, true);
    showProvenance(data);
    drawReportCharts(summary, data.errors || {}, Number(data.errors_total || 0));
    showInsError(summary);
    const base = (data.session && data.session.config && data.session.config.flight_id) || data.session.session_id || "flight";
    // A failed download says why in the page, rather than in the console only.
    const guarded = (f) => () => f().catch((e) => showError("download failed: " + e.message));
    $("download-summary").onclick = guarded(async () => {
      // The summary as the command line prints it (one line); from the server, its own bytes.
      let text = JSON.stringify(summary);
      if (!offline) {
        const answer = await (await starref.api("/v1/sessions/" + encodeURIComponent(data.session.session_id) +
                                                "/summary")).text();
        const inner = answer.match(/^\{"summary":(.*)\}\s*$/s);
        text = inner ? inner[1] : answer;
      }
      download(base + "-summary.json", "application/json", text);
    });
    if (offline) {
      $("download-errors").disabled = true;
      $("download-hint").textContent = "The errors CSV of every epoch: starref estimate --errors-out F, " +
                                       "or starref errors --session ID.";
    } else {
      $("download-errors").onclick = guarded(async () => {
        const res = await starref.api("/v1/sessions/" + encodeURIComponent(data.session.session_id) +
                                      "/attitude-errors", {headers: {"Accept": "text/csv"}});
        download(base + "-errors.csv", "text/csv", await res.text());
      });
    }
    setStatus(offline ? "report (from the file)" : "report", "ok");
    document.body.setAttribute("data-ready", "report");
    document.body.setAttribute("data-ready-ms", String(Math.round(performance.now())));
  }

  async function readErrors(id) {
    const res = await starref.api("/v1/sessions/" + encodeURIComponent(id) + "/attitude-errors?page_size=30000&max_points=" +
                                  MAX_POINTS, {headers: {"Accept": "application/x-ndjson"}});
    const merged = {};
    for (const line of (await res.text()).split("\n")) {
      if (!line.trim()) continue;
      const errors = JSON.parse(line).errors || {};
      for (const [k, v] of Object.entries(errors)) (merged[k] = merged[k] || []).push(...v);
    }
    return merged;
  }

  // The session once finalised may not read so at once (a replica that has not caught up, a
  // network error): asked again, more slowly each time, until it does.
  async function load(id, attempt = 0) {
    try {
      const session = (await starref.json("/v1/sessions/" + encodeURIComponent(id))).session;
      showSession(session);
      if (session.state === "SESSION_STATE_FINALIZED") {
        const [answer, errors] = await Promise.all([starref.json("/v1/sessions/" + encodeURIComponent(id) + "/summary"),
                                                    readErrors(id)]);
        showReport({session, summary: answer.summary, errors, errors_total: answer.summary.epochs.paired}, false);
      } else if (page.finalSeen) {
        setTimeout(() => load(id, attempt + 1), Math.min(10000, 500 * 2 ** attempt));
      } else if (!page.watch) {
        startLive(id);
      }
    } catch (e) {
      if (e.httpStatus === 401) { starref.askForToken(() => load(id)); return; }
      if (e.httpStatus === 404 || e.httpStatus === 403) {
        setStatus("error", "bad");
        showError(e.message);
        return;
      }
      setStatus("retrying…", "warn");
      setTimeout(() => load(id, attempt + 1), Math.min(10000, 500 * 2 ** attempt));
    }
  }

  buildStatisticsTable();
  const inline = document.getElementById("starref-report-data");
  if (inline) {
    $("home-link").removeAttribute("href");
    showReport(starref.parse(inline.textContent), true);
  } else {
    const match = location.pathname.match(/^\/sessions\/([^/]+)$/);
    if (match) load(decodeURIComponent(match[1]));
    else showError("no session id in " + location.pathname);
  }
})();
