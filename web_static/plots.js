// The dashboard's plots, drawn with uPlot (web_static/node_modules, served as /vendor/): for the
// selected run the particles in the hopper against time with the fitted discharge rate and
// Beverloo's line, the kinetic energy and the wall force against the weight, the throughput,
// and a probe of the fields at a clicked point; and the discharge curves of the runs ticked
// "compare", on one plot.
//
// Data, and how it is polled (light: each poll fetches only what is new):
//   GET /api/runs/{id}/series?from=NEXT   series.csv as JSON columns from a byte offset; NEXT is
//                                          the last answer's `next` (every 2 s while a run is
//                                          active, once when it has ended)
//   GET /api/runs/{id}/discharge          the 10-60 % fit and Beverloo's rate, computed by the
//                                          service (analysis/discharge.hpp, as hopper sweep);
//                                          every 6 s while active until the fit is reached
//   GET /api/runs/{id}/probe?r=R&z=Z      the fields at a grid point; again when a new frame
//                                          is written
//   the run list (app.js, every second)   status particle_steps_per_s: the throughput samples
// Each plot's element carries data-points (its x values), which the browser test reads.
'use strict';

const Plots = (() => {
  const POLL_SERIES_MS = 2000;
  const POLL_DISCHARGE_MS = 6000;
  const ACTIVE_STATES = ['queued', 'running', 'paused'];
  const COLORS = ['#2563eb', '#dc2626', '#059669', '#d97706', '#7c3aed', '#0891b2', '#be185d'];
  const available = typeof window.uPlot === 'function';

  const runs = new Map();       // id -> {name, state}: from the run list
  const series = new Map();     // id -> {next, cols, rows, busy, done}
  const discharge = new Map();  // id -> {answer, at}
  const speed = new Map();      // id -> {t: [], avg: [], now: [], last}
  const compared = new Set();
  const charts = {};            // name -> uPlot
  let selected = null;
  let probe = null;             // {id, r, z, answer, frames}

  const $ = (id) => document.getElementById(id);

  async function getJson(url) {
    const res = await Auth.fetch(url);
    const body = await res.json().catch(() => null);
    if (!res.ok) throw new Error((body && body.error) || `${res.status}`);
    return body;
  }

  function active(id) {
    const r = runs.get(id);
    return !r || ACTIVE_STATES.includes(r.state);
  }

  // ---- data ----

  // New rows of series.csv, appended to the run's columns.
  async function pullSeries(id) {
    let s = series.get(id);
    if (!s) {
      s = {next: 0, cols: null, rows: 0, busy: false, done: false};
      series.set(id, s);
    }
    if (s.busy || s.done) return s;
    s.busy = true;
    const final = !active(id);
    try {
      for (let more = true; more;) {
        const a = await getJson(`/api/runs/${id}/series?from=${s.next}`);
        if (!s.cols) {
          s.cols = {};
          for (const c of a.columns) s.cols[c] = [];
        }
        for (const c of a.columns) {
          const into = s.cols[c], from = a.data[c];
          for (let k = 0; k < from.length; ++k) into.push(from[k]);
        }
        s.rows += a.rows;
        s.next = a.next;
        more = a.more;
      }
      // A run that had ended before this pull has no more rows to come.
      if (final) s.done = true;
    } finally {
      s.busy = false;
    }
    return s;
  }

  async function pullDischarge(id, force = false) {
    const d = discharge.get(id);
    const now = Date.now();
    if (!force && d && (d.final || (d.answer.fit.reached && d.answer.beverloo.rate !== null) ||
                        now - d.at < POLL_DISCHARGE_MS)) {
      return d;
    }
    const answer = await getJson(`/api/runs/${id}/discharge`);
    const entry = {answer, at: now, final: !active(id)};
    discharge.set(id, entry);
    return entry;
  }

  // ---- charts ----

  function chart(name, el, opts, data) {
    if (!available) {
      el.textContent = 'uPlot is not installed (npm ci in web_static; scripts/setup.sh does it)';
      return null;
    }
    const width = Math.max(300, el.clientWidth || 560);
    // uPlot keeps its title and legend labels: a chart whose labels changed is made anew.
    const key = JSON.stringify([opts.title, opts.series.map((s) => s.label)]);
    if (charts[name] && charts[name].hopperKey !== key) {
      charts[name].destroy();
      delete charts[name];
    }
    if (!charts[name]) {
      el.textContent = '';
      charts[name] = new uPlot({width, height: 220, ...opts}, data, el);
      charts[name].hopperKey = key;
    } else {
      charts[name].setData(data);
    }
    el.dataset.points = String(data[0].length);
    return charts[name];
  }

  const timeAxis = (label) => ({label, stroke: '#5f6b7a', grid: {stroke: '#eceff3'}});
  const valueAxis = (label, scale, side = 3) =>
      ({label, scale, side, stroke: '#5f6b7a', grid: {show: side === 3, stroke: '#eceff3'}});
  const line = (label, color, scale, extra = {}) =>
      ({label, stroke: color, width: 1.5, scale, spanGaps: false, ...extra});

  function fmtRate(x) {
    return typeof x === 'number' && isFinite(x) ? x.toFixed(2) : '–';
  }

  // Particles in the hopper (initial minus discharged) against time, the fitted rate over its
  // window, and Beverloo's line through the fit's centroid (through the opening before the fit
  // is reached).
  function drawDischarge(id) {
    const s = series.get(id), d = discharge.get(id);
    const el = $('plot-discharge');
    if (!s || !s.cols || !d) return;
    const a = d.answer, fit = a.fit, bev = a.beverloo;
    const t = s.cols.time, n0 = a.initial;
    const inHopper = s.cols.discharged.map((x) => n0 - x);
    const fitLine = t.map((x) => (fit.reached && x >= fit.t_begin && x <= fit.t_end
        ? n0 - (fit.mean_discharged + fit.rate * (x - fit.mean_time)) : null));
    let anchor = null;
    if (fit.reached) anchor = [fit.mean_time, n0 - fit.mean_discharged];
    else if (a.opened_at !== null) anchor = [a.opened_at, n0];
    const bevLine = t.map((x) => {
      if (bev.rate === null || !anchor || a.opened_at === null || x < a.opened_at) return null;
      const y = anchor[1] - bev.rate * (x - anchor[0]);
      return y >= 0 && y <= n0 ? y : null;
    });
    chart('discharge', el, {
      title: 'Particles in the hopper',
      scales: {x: {time: false}},
      axes: [timeAxis('time [sqrt(d/g)]'), valueAxis('particles', 'n')],
      series: [{label: 't'},
        line('in the hopper', COLORS[0], 'n'),
        line(`fit 10-60 %: ${fmtRate(fit.rate)} /t`, COLORS[1], 'n', {dash: [6, 3], width: 2}),
        line(`Beverloo (C ${bev.C}, k ${bev.k}): ${fmtRate(bev.rate)} /t`, COLORS[2], 'n',
             {dash: [2, 3], width: 2})],
    }, [t, inHopper, fitLine, bevLine]);
    $('discharge-note').textContent = fit.reached
      ? `fitted over ${fit.points} rows, t = ${fit.t_begin.toFixed(1)} to ${fit.t_end.toFixed(1)}; ` +
        `Beverloo with the settled bed's bulk density ${fmtRate(bev.bulk_density)}`
      : `the fit needs 60 % discharged (${Math.round(0.6 * n0)} of ${n0}); ` +
        (bev.rate === null ? 'Beverloo needs the settled bed (status packing)'
                           : `Beverloo from the opening at t = ${a.opened_at.toFixed(1)}`);
  }

  // Kinetic energy, and the wall force along g against the weight of what is still simulated.
  function drawForces(id) {
    const s = series.get(id), d = discharge.get(id);
    if (!s || !s.cols || !d) return;
    const g = d.answer.gravity, gn = Math.hypot(g[0], g[1], g[2]) || 1;
    const c = s.cols;
    const along = c.time.map((_, k) =>
        (c.wall_force_x[k] * g[0] + c.wall_force_y[k] * g[1] + c.wall_force_z[k] * g[2]) / gn);
    const weight = c.mass ? c.mass.map((m) => m * gn) : c.time.map(() => null);
    chart('forces', $('plot-forces'), {
      title: 'Kinetic energy; wall force against the weight',
      scales: {x: {time: false}},
      axes: [timeAxis('time [sqrt(d/g)]'), valueAxis('kinetic energy [m g d]', 'E'),
        valueAxis('force [m g]', 'F', 1)],
      series: [{label: 't'},
        line('kinetic energy', COLORS[3], 'E'),
        line('wall force along g', COLORS[0], 'F'),
        line('weight', COLORS[2], 'F', {dash: [5, 3]})],
    }, [c.time, c.kinetic_energy, along, weight]);
  }

  // Throughput samples from the run list: the run's average and the rate since the last sample.
  function sampleSpeed(run) {
    if (!(run.wall_seconds > 0)) return;
    let s = speed.get(run.id);
    if (!s) {
      s = {t: [], avg: [], now: [], last: null};
      speed.set(run.id, s);
    }
    const done = run.particle_steps_per_s * run.wall_seconds;
    if (s.last && run.wall_seconds <= s.last.wall) return;  // nothing new
    let now = null;
    if (s.last && run.state === 'running') {
      now = (done - s.last.done) / (run.wall_seconds - s.last.wall) / 1e6;
    }
    s.t.push(run.time);
    s.avg.push(run.particle_steps_per_s / 1e6);
    s.now.push(now);
    s.last = {wall: run.wall_seconds, done};
  }

  function drawSpeed(id) {
    const s = speed.get(id);
    if (!s || s.t.length === 0) return;
    chart('speed', $('plot-speed'), {
      title: 'Throughput',
      scales: {x: {time: false}},
      axes: [timeAxis('time [sqrt(d/g)]'), valueAxis('M particle-steps / s', 'p')],
      series: [{label: 't'}, line('average since the start', COLORS[0], 'p'),
        line('since the last poll', COLORS[1], 'p', {points: {show: true}})],
    }, [s.t, s.avg, s.now]);
  }

  // The probe: density, u_z and tr(T) of every frame at the grid point nearest the click.
  function drawProbe() {
    if (!probe || !probe.answer) return;
    const f = probe.answer.frames;
    const x = f.map((e) => e.discharge_time);
    const rho = f.map((e) => (e.density === undefined ? null : e.density));
    const uz = f.map((e) => (e.velocity ? e.velocity[2] : null));
    const tr = f.map((e) => (e.stress ? e.stress[0][0] + e.stress[1][1] + e.stress[2][2] : null));
    chart('probe', $('plot-probe'), {
      title: `Fields at r = ${probe.answer.grid_r}, z = ${probe.answer.grid_z}`,
      scales: {x: {time: false}},
      axes: [timeAxis('discharge time [sqrt(d/g)]'), valueAxis('density, u_z', 'v'),
        valueAxis('tr(T) [pi rho_p d g / 6]', 'T', 1)],
      series: [{label: 'T'},
        line('density', COLORS[0], 'v', {points: {show: true}}),
        line('u_z', COLORS[1], 'v', {points: {show: true}}),
        line('tr(T)', COLORS[2], 'T', {points: {show: true}})],
    }, [x, rho, uz, tr]);
    $('probe-note').textContent =
        `clicked r = ${probe.r.toFixed(2)}, z = ${probe.z.toFixed(2)}; grid point ` +
        `(${probe.answer.grid_r}, ${probe.answer.grid_z}); ${f.length} frames ` +
        '(cylindrical components, as stored in fields.h5)';
  }

  // The compared runs' particles in the hopper against discharge time (from the opening on).
  function drawCompare() {
    const ids = [...compared].filter((id) => series.get(id) && series.get(id).cols &&
                                             discharge.get(id));
    const el = $('plot-compare');
    $('compare-note').textContent = ids.length
      ? `${ids.length} run${ids.length === 1 ? '' : 's'}`
      : 'tick "compare" on runs in the list to plot their discharge curves together';
    if (ids.length === 0) {
      if (charts.compare) {
        charts.compare.destroy();
        delete charts.compare;
      }
      el.textContent = '';
      el.dataset.points = '0';
      el.dataset.runs = '0';
      return;
    }
    const tables = ids.map((id) => {
      const c = series.get(id).cols, a = discharge.get(id).answer;
      const xs = [], ys = [];
      for (let k = 0; k < c.time.length; ++k) {
        if (a.opening_stage >= 0 && c.stage[k] < a.opening_stage) continue;
        if (xs.length && c.discharge_time[k] <= xs[xs.length - 1]) continue;
        xs.push(c.discharge_time[k]);
        ys.push(a.initial - c.discharged[k]);
      }
      return [xs, ys];
    });
    const data = uPlot.join(tables);
    chart('compare', el, {
      title: 'Discharge curves',
      scales: {x: {time: false}},
      axes: [timeAxis('discharge time [sqrt(d/g)]'), valueAxis('particles in the hopper', 'n')],
      series: [{label: 't'}, ...ids.map((id, k) => line(
          `${(runs.get(id) || {}).name || 'run'} ${id}`, COLORS[k % COLORS.length], 'n',
          {spanGaps: true}))],
    }, data);
    el.dataset.runs = String(ids.length);
  }

  // ---- polling ----

  async function refresh(id) {
    try {
      await pullSeries(id);
      await pullDischarge(id);
    } catch (e) {
      if (id === selected) $('discharge-note').textContent = `no series yet: ${e.message}`;
      return false;
    }
    return true;
  }

  async function tick() {
    if (selected) {
      const id = selected;
      if (await refresh(id) && id === selected) {
        drawDischarge(id);
        drawForces(id);
      }
    }
    for (const id of [...compared]) {
      if (id !== selected) await refresh(id);
    }
    drawCompare();
  }

  async function fetchProbe() {
    if (!probe) return;
    const p = probe;
    try {
      p.answer = await getJson(`/api/runs/${p.id}/probe?r=${p.r}&z=${p.z}`);
    } catch (e) {
      $('probe-note').textContent = `probe: ${e.message}`;
      return;
    }
    if (p === probe) drawProbe();
  }

  // ---- what app.js calls ----

  function select(id) {
    if (id === selected) return;
    selected = id;
    probe = null;
    for (const name of ['discharge', 'forces', 'speed', 'probe']) {
      if (charts[name]) {
        charts[name].destroy();
        delete charts[name];
      }
    }
    for (const el of ['plot-discharge', 'plot-forces', 'plot-speed', 'plot-probe']) {
      $(el).textContent = '';
      $(el).dataset.points = '0';
    }
    $('probe-note').textContent = 'click a point of a field image (density, stress, ...) to ' +
        'plot its fields against time';
    $('plots').hidden = !id;
    if (id) tick();
  }

  function onRuns(list) {
    for (const r of list) {
      runs.set(r.id, {name: r.name, state: r.state});
      sampleSpeed(r);
    }
    for (const id of [...compared]) if (!runs.has(id)) compared.delete(id);
    if (selected) drawSpeed(selected);
  }

  // A new frames answer: the probe follows the frames as they are written.
  function onFrames(id, frames) {
    if (!probe || probe.id !== id) return;
    const n = frames.fields.length;
    if (n !== probe.frames) {
      probe.frames = n;
      fetchProbe();
    }
  }

  function probeAt(id, r, z) {
    probe = {id, r, z, answer: null, frames: -1};
    fetchProbe();
  }

  function setCompared(id, on) {
    if (on) compared.add(id); else compared.delete(id);
    tick();
  }

  window.addEventListener('resize', () => {
    for (const [name, c] of Object.entries(charts)) {
      const el = $(`plot-${name}`);
      if (el && el.clientWidth) c.setSize({width: el.clientWidth, height: 220});
    }
  });
  setInterval(tick, POLL_SERIES_MS);

  return {select, onRuns, onFrames, probeAt, setCompared, available};
})();
