// The hopper dashboard: runs with their state and progress (polled), a form to start a run from
// a preset with a few overrides, and per run the rendered images over discharge time (a movie
// with Play; a click on a field image probes the fields there) and its files. The plots are
// plots.js's. Plain JS against the service's API (SPEC.md "HTTP API"); text is always set as
// text.
'use strict';

const $ = (id) => document.getElementById(id);
// Run states (status.json "state"), named once.
const STATE = Object.freeze({
  QUEUED: 'queued', RUNNING: 'running', PAUSED: 'paused',
  FINISHED: 'finished', FAILED: 'failed', STOPPED: 'stopped',
});
const ACTIVE = [STATE.RUNNING, STATE.PAUSED];
// Image kinds and what each is drawn from ("snapshots", "fields" or "settings"), from
// GET /api/image_kinds: the service's one list.
let kindSource = {};
const FILES = ['scene.json', 'status.json', 'series.csv', 'snapshots.h5', 'fields.h5'];
const POLL_RUNS_MS = 1000;
const POLL_FRAMES_MS = 2500;
const MOVIE_STEP_MS = 700;  // the least time a movie shows each image

let presets = [];
let selected = null;      // id of the run shown in the detail panel
let frames = null;        // its /frames answer
let followLatest = true;  // the slider stays at the newest time as times arrive
let imageUrl = null;      // what the image shows (or is loading)
let imageBusy = false;
let imageFrame = null;    // a field image's pixel map (X-Hopper-Plot-Frame), for clicks
let probePoint = null;    // the world point {x, z} probed, marked on field images
let playing = false;      // the slider steps through the times by itself

async function api(path, options = {}) {
  const res = await Auth.fetch(path, options);
  const text = await res.text();
  let body = null;
  if (text) {
    try { body = JSON.parse(text); } catch (e) { body = text; }
  }
  if (!res.ok) throw new Error((body && body.error) || `${res.status} ${res.statusText}`);
  return body;
}

function el(tag, cls, text) {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
}

function fmt(x, digits = 2) {
  return typeof x === 'number' ? x.toFixed(digits) : '–';
}

function dischargeStageIndex(scene) {
  const stages = scene.stages || [];
  const k = stages.findIndex((s) => s.open_orifice);
  return k >= 0 ? k : stages.length - 1;
}

// ---- presets and the form ----

async function loadPresets() {
  presets = await api('/api/presets');
  const sel = $('preset');
  sel.textContent = '';
  for (const p of presets) sel.append(new Option(p.name, p.name));
  const small = presets.findIndex((p) => p.name === 'hopper-small');
  if (small >= 0) sel.selectedIndex = small;
  fillForm();
}

function currentPreset() {
  return presets.find((p) => p.name === $('preset').value);
}

function fillForm() {
  const p = currentPreset();
  if (!p) return;
  const s = p.scene;
  $('preset-description').textContent = p.description || '';
  $('count').value = s.particles && s.particles.fill ? s.particles.fill.count : '';
  $('count').disabled = !(s.particles && s.particles.fill);
  $('orifice').value = s.hopper ? s.hopper.orifice_diameter : '';
  $('orifice').disabled = !s.hopper;
  const stage = (s.stages || [])[dischargeStageIndex(s)] || {};
  $('discharge').value = stage.duration !== undefined ? stage.duration : (stage.max_duration || '');
  scheduleEstimate();
}

// The overrides as --set paths: only those that differ from the preset.
function overrides() {
  const p = currentPreset();
  const s = p.scene;
  const set = {};
  const count = Number($('count').value);
  if (!$('count').disabled && $('count').value !== '' && count !== s.particles.fill.count) {
    set['particles.fill.count'] = count;
  }
  const orifice = Number($('orifice').value);
  if (!$('orifice').disabled && $('orifice').value !== '' && orifice !== s.hopper.orifice_diameter) {
    set['hopper.orifice_diameter'] = orifice;
  }
  if ($('discharge').value !== '') {
    const k = dischargeStageIndex(s);
    const stage = s.stages[k];
    const d = Number($('discharge').value);
    if (stage.duration !== undefined) {
      if (d !== stage.duration) set[`stages.${k}.duration`] = d;
    } else if (d !== stage.max_duration) {
      // A stage that ends on a condition: the duration is its cap, and its minimum stays below.
      set[`stages.${k}.max_duration`] = d;
      if ((stage.min_duration || 0) >= d) set[`stages.${k}.min_duration`] = 0;
    }
  }
  return set;
}

// ---- the cost estimate (POST /api/estimate), shown before a run starts ----

function seconds(x) {
  if (typeof x !== 'number' || !isFinite(x)) return '–';
  if (x < 1) return `${x.toFixed(2)} s`;
  if (x < 120) return `${x.toFixed(0)} s`;
  if (x < 7200) return `${(x / 60).toFixed(1)} min`;
  if (x < 2 * 86400) return `${(x / 3600).toFixed(1)} h`;
  return `${(x / 86400).toPrecision(3)} days`;
}

function bytes(x) {
  if (typeof x !== 'number' || !isFinite(x)) return '–';
  const units = ['B', 'kB', 'MB', 'GB', 'TB', 'PB'];
  let u = 0;
  while (x >= 1000 && u < units.length - 1) { x /= 1000; ++u; }
  return `${u === 0 ? x.toFixed(0) : x.toPrecision(3)} ${units[u]}`;
}

let estimateSeq = 0;      // answers of older requests are dropped
let estimateTimer = null;

function showEstimate(r) {
  const e = r.estimate;
  const ex = e.expected, b = e.bound;
  $('estimate-summary').textContent =
    `Estimate: ${seconds(e.wall_seconds)} expected on ${e.threads} threads ` +
    `(at most ${seconds(e.wall_seconds_bound)}; limit ${seconds(r.limits.max_work_seconds)}), ` +
    `output ${bytes(e.output_bytes)} (at most ${bytes(e.output_bytes_bound)}; limit ` +
    `${bytes(r.limits.max_output_bytes)}), peak memory ${bytes(e.peak_memory_bytes)}.`;
  const table = $('estimate-table');
  table.textContent = '';
  const head = table.insertRow();
  for (const h of ['', 'expected', 'at most']) head.append(el('th', '', h));
  const row = (name, a, c) => {
    const tr = table.insertRow();
    tr.append(el('th', '', name), el('td', '', a), el('td', '', c));
  };
  row('particle-steps', ex.particle_steps.toPrecision(3), b.particle_steps.toPrecision(3));
  row('simulation', seconds(ex.seconds.simulation + ex.seconds.fill),
      seconds(b.seconds.simulation + b.seconds.fill));
  row(`averaging (${ex.frames} frames)`, seconds(ex.seconds.averaging), seconds(b.seconds.averaging));
  row(`rendering (${ex.images} images, ${ex.vtus} VTUs)`, seconds(ex.seconds.rendering),
      seconds(b.seconds.rendering));
  row('snapshots + contacts', bytes(ex.output_bytes.snapshots + ex.output_bytes.contacts),
      bytes(b.output_bytes.snapshots + b.output_bytes.contacts));
  row('fields, images, VTUs', bytes(ex.output_bytes.fields + ex.output_bytes.images + ex.output_bytes.vtus),
      bytes(b.output_bytes.fields + b.output_bytes.images + b.output_bytes.vtus));
  row('stop takes effect within', seconds(e.stop_latency_seconds), e.stop_latency_what);
  const refusal = $('estimate-refusal');
  refusal.hidden = r.admitted;
  refusal.textContent = r.admitted ? '' : `Would be refused (${r.refused.status}): ${r.refused.error}`;
  $('start').disabled = !r.admitted;
}

async function updateEstimate() {
  const seq = ++estimateSeq;
  if (!currentPreset()) return;
  $('estimate-summary').textContent = 'estimating…';
  try {
    const r = await api('/api/estimate', {
      method: 'POST',
      headers: {'Content-Type': 'application/json'},
      body: JSON.stringify({preset: $('preset').value, set: overrides()}),
    });
    if (seq === estimateSeq) showEstimate(r);
  } catch (e) {
    if (seq !== estimateSeq) return;
    $('estimate-summary').textContent = `no estimate: ${e.message}`;
    $('estimate-table').textContent = '';
    $('estimate-refusal').hidden = true;
    $('start').disabled = false;  // the server's answer to the start says what is wrong
  }
}

// After an edit settles (a key press each is too many requests).
function scheduleEstimate() {
  clearTimeout(estimateTimer);
  estimateTimer = setTimeout(updateEstimate, 250);
}

async function startRun(ev) {
  ev.preventDefault();
  $('form-error').textContent = '';
  $('start').disabled = true;
  try {
    const r = await api('/api/runs', {
      method: 'POST',
      headers: {'Content-Type': 'application/json'},
      body: JSON.stringify({preset: $('preset').value, set: overrides()}),
    });
    await refreshRuns();
    select(r.id);
  } catch (e) {
    $('form-error').textContent = e.message;
  } finally {
    $('start').disabled = false;
    updateEstimate();
  }
}

// ---- the list of runs ----

function runItem(run) {
  let li = document.querySelector(`#runs li[data-id="${run.id}"]`);
  if (!li) {
    li = el('li', 'run');
    li.dataset.id = run.id;
    const head = el('div', 'run-head');
    head.append(el('span', 'name'), el('span', 'id'), el('span', 'state'));
    const bar = el('div', 'bar');
    bar.append(el('div', 'fill'));
    const buttons = el('div', 'buttons');
    const compare = el('label', 'compare');
    const box = el('input');
    box.type = 'checkbox';
    box.className = 'compare-box';
    box.addEventListener('click', (ev) => ev.stopPropagation());
    box.addEventListener('change', () => Plots.setCompared(run.id, box.checked));
    compare.addEventListener('click', (ev) => ev.stopPropagation());
    compare.append(box, document.createTextNode('compare'));
    for (const action of ['pause', 'resume', 'stop', 'delete']) {
      const b = el('button', `btn-${action}`, action[0].toUpperCase() + action.slice(1));
      b.type = 'button';
      b.dataset.action = action;
      b.addEventListener('click', (ev) => {
        ev.stopPropagation();
        control(run.id, action);
      });
      buttons.append(b);
    }
    buttons.append(compare);
    li.append(head, bar, el('div', 'run-meta'), el('div', 'error'), buttons);
    li.addEventListener('click', () => select(run.id));
  }
  li.querySelector('.name').textContent = run.name;
  li.querySelector('.id').textContent = run.id;
  const state = li.querySelector('.state');
  state.textContent = run.state;
  state.className = `state state-${run.state}`;
  const bar = li.querySelector('.bar');
  bar.dataset.progress = String(run.progress);
  bar.title = `${(100 * run.progress).toFixed(1)} %`;
  li.querySelector('.fill').style.width = `${(100 * run.progress).toFixed(2)}%`;
  li.querySelector('.run-meta').textContent =
      `${run.stage || '–'} · t = ${fmt(run.time)} (discharge ${fmt(run.discharge_time)}) · ` +
      `${run.particles} in, ${run.discharged} out · ${(100 * run.progress).toFixed(1)} %`;
  li.querySelector('.error').textContent = run.error || '';
  const can = {
    pause: run.state === STATE.RUNNING,
    resume: run.state === STATE.PAUSED,
    stop: run.state === STATE.QUEUED || ACTIVE.includes(run.state),
    delete: true,
  };
  for (const b of li.querySelectorAll('button')) b.disabled = !can[b.dataset.action];
  li.classList.toggle('selected', run.id === selected);
  return li;
}

async function refreshRuns() {
  let list;
  try {
    list = await api('/api/runs');
  } catch (e) {
    $('health').textContent = `service unreachable: ${e.message}`;
    $('health').className = 'health bad';
    return;
  }
  Plots.onRuns(list);
  const ul = $('runs');
  const items = list.map(runItem);
  ul.replaceChildren(...items);
  $('no-runs').hidden = list.length > 0;
  const active = list.filter((r) => ACTIVE.includes(r.state)).length;
  const queued = list.filter((r) => r.state === STATE.QUEUED).length;
  $('health').textContent = `${list.length} runs · ${active} active · ${queued} queued`;
  $('health').className = 'health ok';
  if (selected) {
    const run = list.find((r) => r.id === selected);
    if (!run) {
      selected = null;
      $('detail').hidden = true;
      Plots.select(null);
    } else {
      $('detail-status').textContent =
          `${run.state} · stage ${run.stage || '–'} · t = ${fmt(run.time)} · ` +
          `${run.particles} particles, ${run.discharged} discharged · ` +
          `${(run.particle_steps_per_s / 1e6).toFixed(2)} M particle-steps/s`;
    }
  }
}

async function control(id, action) {
  try {
    if (action === 'delete') {
      if (!window.confirm(`Delete run ${id} and its files?`)) return;
      await api(`/api/runs/${id}`, {method: 'DELETE'});
    } else {
      await api(`/api/runs/${id}/${action}`, {method: 'POST'});
    }
  } catch (e) {
    window.alert(e.message);
  }
  refreshRuns();
}

// ---- one run: images over time, files ----

function select(id) {
  if (selected !== id) {
    selected = id;
    frames = null;
    followLatest = true;
    imageUrl = null;
    imageFrame = null;
    probePoint = null;
    $('probe-marker').hidden = true;
    $('image').removeAttribute('src');
    $('image-note').textContent = '';
  }
  Plots.select(id);
  $('detail').hidden = false;
  $('detail-title').textContent = `Run ${id}`;
  for (const li of document.querySelectorAll('#runs li')) {
    li.classList.toggle('selected', li.dataset.id === id);
  }
  loadFrames();
}

function timesFor(kind) {
  if (!frames) return [];
  if (kindSource[kind] === 'snapshots') return frames.snapshots;
  if (kindSource[kind] === 'settings') return [];
  return frames.fields;
}

function currentTime() {
  const times = timesFor($('kind').value);
  if (times.length === 0) return null;
  return times[Math.min(Number($('slider').value), times.length - 1)];
}

function updateSlider() {
  const times = timesFor($('kind').value);
  const slider = $('slider');
  slider.max = String(Math.max(0, times.length - 1));
  slider.disabled = times.length < 2;
  if (followLatest) slider.value = slider.max;
  const t = currentTime();
  $('time-label').textContent = t === null ? '–' : fmt(t, 3);
}

function link(href, text) {
  const a = el('a', null, text);
  a.href = href;
  return Auth.link(a);
}

function updateFiles() {
  const ul = $('files');
  ul.textContent = '';
  const base = `/api/runs/${selected}`;
  for (const f of FILES) {
    if (!frames || frames.files[f] === undefined) continue;
    const li = el('li');
    li.append(link(`${base}/${f}`, f), el('span', 'size', ` ${(frames.files[f] / 1024).toFixed(1)} KiB`));
    ul.append(li);
  }
  const tSnap = frames && frames.snapshots.length ? frames.snapshots : null;
  const tField = frames && frames.fields.length ? frames.fields : null;
  const kind = $('kind').value;
  const t = currentTime();
  const pick = (times) => (t !== null && times.includes(t) ? t : times[times.length - 1]);
  if (tSnap) {
    const ts = kindSource[kind] === 'snapshots' ? pick(tSnap) : tSnap[tSnap.length - 1];
    for (const what of ['particles', 'contacts']) {
      const li = el('li');
      li.append(link(`${base}/${what}.vtu?t=${ts}`, `${what}.vtu`), el('span', 'size', ` t = ${fmt(ts, 3)}`));
      ul.append(li);
    }
  }
  if (tField) {
    const tf = kindSource[kind] !== 'snapshots' ? pick(tField) : tField[tField.length - 1];
    const li = el('li');
    li.append(link(`${base}/fields.vtu?t=${tf}`, 'fields.vtu'), el('span', 'size', ` t = ${fmt(tf, 3)}`));
    ul.append(li);
  }
}

async function loadFrames() {
  if (!selected) return;
  const id = selected;
  let f;
  try {
    f = await api(`/api/runs/${id}/frames`);
  } catch (e) {
    $('image-note').textContent = e.message;
    return;
  }
  if (id !== selected) return;
  frames = f;
  Plots.onFrames(id, f);
  const kindSel = $('kind');
  if (kindSel.options.length === 0 && Object.keys(kindSource).length > 0) {
    for (const k of Object.keys(kindSource)) kindSel.append(new Option(k.replace(/_/g, ' '), k));
    kindSel.value = 'particles';
  }
  updateSlider();
  updateFiles();
  showImage();
}

async function showImage() {
  if (!selected || !frames) return;
  const kind = $('kind').value;
  const times = timesFor(kind);
  const t = currentTime();
  if (kindSource[kind] !== 'settings' && times.length === 0) {
    $('image-note').textContent = kindSource[kind] === 'snapshots'
        ? 'no snapshot stored yet' : 'no fields frame yet (the averaging writes them at averaging.times)';
    return;
  }
  const url = `/api/runs/${selected}/images/${kind}.png` + (t === null ? '' : `?t=${t}`);
  if (url === imageUrl || imageBusy) return;
  imageBusy = true;
  imageUrl = url;
  $('image-note').textContent = 'rendering…';
  try {
    const res = await Auth.fetch(url);
    if (!res.ok) {
      let msg = `${res.status}`;
      try { msg = (await res.json()).error; } catch (e) { /* not JSON */ }
      throw new Error(msg);
    }
    const header = res.headers.get('X-Hopper-Plot-Frame');
    const blob = await res.blob();
    const img = $('image');
    if (img.src.startsWith('blob:')) URL.revokeObjectURL(img.src);
    await new Promise((ok) => {
      img.onload = ok;
      img.onerror = ok;
      img.src = URL.createObjectURL(blob);
    });
    imageFrame = header ? JSON.parse(header) : null;
    img.classList.toggle('clickable', imageFrame !== null);
    placeMarker();
    $('image-note').textContent =
        `${kind.replace(/_/g, ' ')} at discharge time ${t === null ? '(scene settings)' : fmt(t, 3)}`;
  } catch (e) {
    imageUrl = null;  // try again at the next poll
    $('image-note').textContent = `no image: ${e.message}`;
  } finally {
    imageBusy = false;
  }
  // The slider may have moved while this one rendered.
  const now = `/api/runs/${selected}/images/${$('kind').value}.png` +
      (currentTime() === null ? '' : `?t=${currentTime()}`);
  if (now !== imageUrl) showImage();
}

// ---- the probe: a click on a field image ----

// The world point (x, z) [d] at a click on the image, by the inverse of its pixel map.
function worldAt(ev) {
  const img = $('image');
  const f = imageFrame;
  const col = ev.offsetX * img.naturalWidth / img.clientWidth;
  const row = ev.offsetY * img.naturalHeight / img.clientHeight;
  return {
    x: f.center_x + (col - f.width / 2) * f.world_per_pixel,
    z: f.center_z + (f.height / 2 - row) * f.world_per_pixel,
  };
}

function placeMarker() {
  const m = $('probe-marker');
  const img = $('image');
  if (!probePoint || !imageFrame || !img.naturalWidth) {
    m.hidden = true;
    return;
  }
  const f = imageFrame;
  const col = f.width / 2 + (probePoint.x - f.center_x) / f.world_per_pixel;
  const row = f.height / 2 - (probePoint.z - f.center_z) / f.world_per_pixel;
  m.style.left = `${col * img.clientWidth / img.naturalWidth}px`;
  m.style.top = `${row * img.clientHeight / img.naturalHeight}px`;
  m.hidden = false;
}

function probeClick(ev) {
  if (!selected || !imageFrame) return;
  probePoint = worldAt(ev);
  placeMarker();
  // The image is mirrored about the axis: r = |x|.
  Plots.probeAt(selected, Math.abs(probePoint.x), probePoint.z);
}

// ---- the movie: the slider steps by itself, then follows the newest time ----

function movieStep() {
  if (!playing || imageBusy || !frames) return;
  const slider = $('slider');
  if (Number(slider.value) < Number(slider.max)) {
    slider.value = String(Number(slider.value) + 1);
    followLatest = Number(slider.value) === Number(slider.max);
    updateSlider();
    updateFiles();
    showImage();
  }
}

function setPlaying(on) {
  playing = on;
  $('play').textContent = on ? 'Pause movie' : 'Play';
  if (on && Number($('slider').value) === Number($('slider').max)) {
    $('slider').value = '0';  // from the first time
    followLatest = false;
    updateSlider();
    updateFiles();
    showImage();
  }
}

// ---- wiring ----

function init() {
  $('preset').addEventListener('change', fillForm);
  $('start-form').addEventListener('submit', startRun);
  for (const id of ['count', 'orifice', 'discharge']) $(id).addEventListener('input', scheduleEstimate);
  $('kind').addEventListener('change', () => {
    followLatest = true;
    updateSlider();
    updateFiles();
    showImage();
  });
  $('slider').addEventListener('input', () => {
    followLatest = Number($('slider').value) === Number($('slider').max);
    updateSlider();
    updateFiles();
    showImage();
  });
  $('image').addEventListener('click', probeClick);
  $('play').addEventListener('click', () => setPlaying(!playing));
  window.addEventListener('resize', placeMarker);
  setInterval(movieStep, MOVIE_STEP_MS);
  loadPresets().catch((e) => { $('form-error').textContent = `presets: ${e.message}`; });
  api('/api/image_kinds').then((kinds) => {
    kindSource = Object.fromEntries(kinds.map((k) => [k.name, k.drawn_from]));
  }).catch((e) => { $('image-note').textContent = `image kinds: ${e.message}`; });
  refreshRuns();
  setInterval(refreshRuns, POLL_RUNS_MS);
  setInterval(loadFrames, POLL_FRAMES_MS);
}

init();
