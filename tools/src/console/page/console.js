// The servo console's page: draws what the server's perception found, sends the tuning,
// and shows the run. No framework: the DOM, a canvas and one SVG.
'use strict';

const MARKERS = ['effector', 'object', 'fixed'];
const LIVE_POLL_MS = 250;
const RUN_RETRY_MS = 1000;
const $ = (id) => document.getElementById(id);

// What the page shows now (read by the browser tests through window.consoleView).
const view = {
  live: null,        // the last /api/live answer drawn
  masks: {},         // marker -> decoded mask image of `live`
  frame: null,       // decoded frame image of `live`
  tuning: null,      // marker -> settings, as the server holds them
  selected: 'effector',
  run: null,
  runFrame: null,
  labels: [],        // the marker labels drawn: {marker, x, y, w, h} (canvas pixels)
  pixel: null,       // the last /api/pixel answer shown
  playback: null,    // a recording's timeline: {frames, playing, position}
  zoom: 1,
};
window.consoleView = view;

// The token the console printed at start (its `open:` address carries `?token=…`): every
// change sends it; the server never serves it. Kept for this tab only (a reload keeps it)
// and taken out of the address bar.
const TOKEN_KEY = 'servo-console-token';
const token = (() => {
  const given = new URLSearchParams(location.search).get('token');
  let kept = null;
  try {
    if (given) sessionStorage.setItem(TOKEN_KEY, given);
    kept = sessionStorage.getItem(TOKEN_KEY);
  } catch (e) { /* no storage: the address's token for this load only */ }
  if (given) history.replaceState(null, '', location.pathname + location.hash);
  return given || kept;
})();

async function api(path, body) {
  const headers = { 'Content-Type': 'application/json' };
  if (token) headers['X-Console-Token'] = token;
  const init = body === undefined ? {} : {
    method: 'POST',
    headers,
    body: JSON.stringify(body),
  };
  const r = await fetch(path, init);
  let j = null;
  try { j = await r.json(); } catch (e) { j = { error: `${r.status} ${r.statusText}` }; }
  if (!r.ok) { const e = new Error(j.error || r.statusText); e.field = j.field; throw e; }
  return j;
}

function loadImage(src) {
  return new Promise((resolve, reject) => {
    const img = new Image();
    img.onload = () => resolve(img);
    img.onerror = () => reject(new Error('image did not decode'));
    img.src = src;
  });
}

function fmt(x, digits) { return Number(x).toFixed(digits); }
function rangeText(r, digits) { return `${fmt(r[0], digits)}–${fmt(r[1], digits)}`; }

// ---- live view -------------------------------------------------------------------------

let shownKey = [0, 0]; // [generation, frame] of the drawn analysis

async function showLive(a) {
  // Never go back to an older analysis than the one shown (a poll racing a tuning answer).
  if (a.generation < shownKey[0] || (a.generation === shownKey[0] && a.frame < shownKey[1])) return;
  const [frame, ...masks] = await Promise.all(
    [loadImage(a.image)].concat(MARKERS.map((m) => loadImage(a.markers[m].mask))));
  if (a.generation < shownKey[0] || (a.generation === shownKey[0] && a.frame < shownKey[1])) return;
  shownKey = [a.generation, a.frame];
  view.live = a;
  view.frame = frame;
  MARKERS.forEach((m, i) => { view.masks[m] = masks[i]; });
  drawLive();
  for (const m of MARKERS) {
    const v = a.markers[m];
    const b = v.blob;
    $(`${m}-found`).textContent = v.found ? 'yes' : 'no';
    $(`${m}-found`).className = v.found ? 'ok' : 'bad';
    $(`${m}-centroid`).textContent = b ? `(${fmt(b.cx, 2)}, ${fmt(b.cy, 2)})` : '–';
    $(`${m}-area`).textContent = b ? b.area : '–';
    $(`${m}-box`).textContent = b ? `${b.box[0]},${b.box[1]}–${b.box[2]},${b.box[3]}` : '–';
    $(`${m}-mask`).textContent = v.mask_pixels;
    const roi = v.settings.roi;
    $(`${m}-roi`).textContent = roi ? roi.join(', ') : 'none';
    $(`${m}-min-area`).textContent = v.settings.min_area;
    document.querySelector(`.swatch[data-marker="${m}"]`).style.background = v.colour;
  }
  $('blob-count').textContent = `${a.blobs.length} blobs of the marker colours (white boxes)` +
    (a.overflow.runs || a.overflow.blobs ? `; overflow: ${a.overflow.runs} runs, ${a.overflow.blobs} blobs` : '');
  $('live-status').textContent = `frame ${a.seq}` + (a.source_stopped ? ` — source stopped: ${a.source_stopped}` : '');
  $('overlap-msg').textContent = (a.overlaps || []).join(' · ');
  showLegend(a);
  showPosition(a.position);
  document.body.dataset.liveGeneration = a.generation;
  document.body.dataset.liveFrame = a.frame;
}

function cross(ctx, x, y, r) {
  ctx.beginPath();
  ctx.moveTo(x - r, y); ctx.lineTo(x + r, y);
  ctx.moveTo(x, y - r); ctx.lineTo(x, y + r);
  ctx.stroke();
}

// Boxes are inclusive pixel ranges: the outline runs through the outer pixels' centres.
function box(ctx, b) {
  ctx.strokeRect(b[0] + 0.5, b[1] + 0.5, b[2] - b[0], b[3] - b[1]);
}

// The colour word of a hue range's middle (the marker's own colour, not its overlay's).
function hueWord(hue) {
  const [lo, hi] = hue;
  const mid = (lo <= hi ? (lo + hi) / 2 : ((lo + hi + 360) / 2) % 360);
  const words = [[15, 'red'], [45, 'orange'], [70, 'yellow'], [165, 'green'], [195, 'cyan'],
    [255, 'blue'], [290, 'violet'], [335, 'magenta'], [360, 'red']];
  return words.find(([end]) => mid < end)[1];
}

// What each overlay colour means: the overlays are the complement of the marker's colour,
// so that they stand out on it.
function showLegend(a) {
  const items = MARKERS.map((m) => {
    const v = a.markers[m];
    const li = document.createElement('li');
    li.dataset.marker = m;
    const sw = document.createElement('span');
    sw.className = 'swatch';
    sw.style.background = v.colour;
    li.appendChild(sw);
    li.appendChild(document.createTextNode(
      `${m} (a ${hueWord(v.settings.hue)} marker, hue ${rangeText(v.settings.hue, 0)}°): its mask, box, centroid and label` +
      (v.settings.roi ? ', dashed: its ROI' : '')));
    return li;
  });
  const white = document.createElement('li');
  white.textContent = 'white boxes: other blobs of the marker colours (not chosen)';
  $('legend').replaceChildren(...items, white);
}

// A label's place: right of its box, moved down past every label already placed.
function placeLabel(ctx, text, x, y, placed) {
  const w = ctx.measureText(text).width + 2;
  const h = 13;
  const c = $('live-canvas');
  let r = { x: Math.min(x, c.width - w), y: Math.max(0, y), w, h };
  const hits = (q) => r.x < q.x + q.w && q.x < r.x + r.w && r.y < q.y + q.h && q.y < r.y + r.h;
  for (let k = 0; k < 20 && placed.some(hits); k++) {
    const below = Math.max(...placed.filter(hits).map((q) => q.y + q.h));
    r = { x: r.x, y: below + 1 > c.height - h ? Math.max(0, r.y - h - 1) : below + 1, w, h };
  }
  return r;
}

function drawLive() {
  const a = view.live;
  if (!a) return;
  const c = $('live-canvas');
  if (c.width !== a.width || c.height !== a.height) {
    c.width = a.width; c.height = a.height; setZoom(view.zoom);
  }
  const ctx = c.getContext('2d');
  ctx.imageSmoothingEnabled = false;
  ctx.drawImage(view.frame, 0, 0);
  if ($('show-masks').checked) {
    ctx.globalAlpha = 0.55;
    for (const m of MARKERS) ctx.drawImage(view.masks[m], 0, 0);
    ctx.globalAlpha = 1;
  }
  ctx.lineWidth = 1;
  if ($('show-boxes').checked) {
    ctx.strokeStyle = 'rgba(255, 255, 255, 0.8)';
    for (const b of a.blobs) box(ctx, b.box);
  }
  const placed = [];
  for (const m of MARKERS) {
    const v = a.markers[m];
    ctx.strokeStyle = v.colour;
    if ($('show-rois').checked && v.settings.roi) {
      const r = v.settings.roi;
      ctx.setLineDash([6, 4]);
      ctx.strokeRect(r[0] + 0.5, r[1] + 0.5, r[2] - r[0] - 1, r[3] - r[1] - 1);
      ctx.setLineDash([]);
    }
    if (v.blob) {
      ctx.lineWidth = 2;
      box(ctx, v.blob.box);
      ctx.lineWidth = 1;
      cross(ctx, v.blob.cx + 0.5, v.blob.cy + 0.5, 6);
      ctx.font = '12px sans-serif';
      const text = `${m} ${v.blob.area}`;
      const r = placeLabel(ctx, text, v.blob.box[2] + 4, v.blob.box[1] - 2, placed);
      placed.push(Object.assign({ marker: m }, r));
      // A dark backing keeps the label readable on any picture.
      ctx.fillStyle = 'rgba(0, 0, 0, 0.6)';
      ctx.fillRect(r.x - 1, r.y, r.w, r.h);
      ctx.fillStyle = v.colour;
      ctx.fillText(text, r.x, r.y + 10);
    }
  }
  view.labels = placed;
}

// ---- pixel readout, zoom, timeline -----------------------------------------------------

function canvasPixel(ev) {
  // offsetX/Y are CSS pixels from the canvas's padding edge (inside its border).
  const c = $('live-canvas');
  return [
    Math.min(c.width - 1, Math.max(0, Math.floor(ev.offsetX * c.width / c.clientWidth))),
    Math.min(c.height - 1, Math.max(0, Math.floor(ev.offsetY * c.height / c.clientHeight))),
  ];
}

// One readout request in flight; the newest pointer position is asked when it returns.
let pixelBusy = false;
let pixelWanted = null;

async function readPixel(x, y) {
  if (pixelBusy) { pixelWanted = [x, y]; return; }
  pixelBusy = true;
  try {
    const p = await api(`/api/pixel?x=${x}&y=${y}`);
    view.pixel = p;
    const [h, s, v] = p.hsv;
    const cls = p.markers.length ? p.markers.join(', ') : 'background';
    const inRange = p.in_range.length ? p.in_range.join(', ') : 'no marker';
    $('pixel-readout').textContent = `(${p.x}, ${p.y})  H ${fmt(h, 0)}°  S ${fmt(s, 2)}  V ${fmt(v, 2)}` +
      `  ·  YUV ${p.yuv.join(', ')}  ·  class: ${cls}  ·  in the range of: ${inRange}`;
  } catch (e) {
    $('pixel-readout').textContent = `no readout: ${e.message}`;
  } finally {
    pixelBusy = false;
    if (pixelWanted) { const [wx, wy] = pixelWanted; pixelWanted = null; readPixel(wx, wy); }
  }
}

function setZoom(z) {
  view.zoom = z;
  const c = $('live-canvas');
  c.style.width = `${c.width * z}px`;
  c.style.height = `${c.height * z}px`;
}

function showPosition(position) {
  const p = view.playback;
  if (!p || position === undefined) return;
  p.position = position;
  if (!seeking) $('seek').value = position;
  $('position-text').textContent = `frame ${position + 1}/${p.frames}${p.playing ? '' : ' (paused)'}`;
}

let seeking = false;

async function playback(body) {
  try {
    view.playback = await api('/api/playback', body);
    $('play').textContent = view.playback.playing ? 'pause' : 'play';
    showPosition(view.playback.position);
  } catch (e) {
    $('position-text').textContent = `timeline: ${e.message}`;
  }
}

async function pollLive() {
  try {
    await showLive(await api('/api/live'));
  } catch (e) {
    $('live-status').textContent = `no picture: ${e.message}`;
  } finally {
    setTimeout(pollLive, LIVE_POLL_MS);
  }
}

// ---- tuning ----------------------------------------------------------------------------

const SLIDERS = [['h-min', 'hue', 0, 0], ['h-max', 'hue', 1, 0],
  ['s-min', 'saturation', 0, 2], ['s-max', 'saturation', 1, 2],
  ['v-min', 'value', 0, 2], ['v-max', 'value', 1, 2]];

function showControls() {
  const t = view.tuning && view.tuning[view.selected];
  if (!t) return;
  for (const [id, key, i, digits] of SLIDERS) {
    $(id).value = t[key][i];
    $(`${id}-out`).textContent = fmt(t[key][i], digits);
  }
  $('min-area').value = t.min_area;
  $('roi-on').checked = !!t.roi;
  const roi = t.roi || [0, 0, view.live ? view.live.width : 640, view.live ? view.live.height : 480];
  ['x0', 'y0', 'x1', 'y1'].forEach((k, i) => { $(`roi-${k}`).value = roi[i]; $(`roi-${k}`).disabled = !t.roi; });
}

function controlsTuning() {
  const num = (id) => Number($(id).value);
  return {
    marker: view.selected,
    hue: [num('h-min'), num('h-max')],
    saturation: [num('s-min'), num('s-max')],
    value: [num('v-min'), num('v-max')],
    min_area: num('min-area'),
    roi: $('roi-on').checked ? ['x0', 'y0', 'x1', 'y1'].map((k) => num(`roi-${k}`)) : null,
  };
}

// One tuning request in flight at a time; the newest wish is sent when it returns.
let tuneBusy = false;
let tunePending = null;

async function sendTuning(t) {
  if (tuneBusy) { tunePending = t; return; }
  tuneBusy = true;
  try {
    const a = await api('/api/tuning', t);
    view.tuning[t.marker] = a.markers[t.marker].settings;
    $('tune-msg').textContent = '';
    $('tune-msg').className = 'msg';
    await showLive(a);
  } catch (e) {
    $('tune-msg').textContent = e.message;
    $('tune-msg').className = 'msg bad';
  } finally {
    tuneBusy = false;
    if (tunePending) { const next = tunePending; tunePending = null; sendTuning(next); }
  }
}

function onControl() {
  for (const [id, , , digits] of SLIDERS) $(`${id}-out`).textContent = fmt($(id).value, digits);
  ['x0', 'y0', 'x1', 'y1'].forEach((k) => { $(`roi-${k}`).disabled = !$('roi-on').checked; });
  const t = controlsTuning();
  view.tuning[view.selected] = { hue: t.hue, saturation: t.saturation, value: t.value, min_area: t.min_area, roi: t.roi };
  sendTuning(t);
}

async function onCanvasClick(ev) {
  const [x, y] = canvasPixel(ev);
  const marker = view.selected;
  try {
    const p = await api('/api/propose', { marker, x, y });
    const msg = $('propose-msg');
    msg.textContent = `${p.message} (hue ${rangeText(p.proposal.hue, 0)}°, saturation ${rangeText(p.proposal.saturation, 2)}, value ${rangeText(p.proposal.value, 2)})`;
    msg.className = p.apply ? 'msg ok' : 'msg bad';
    // Only a proposal that finds the clicked marker and takes no other's colours is applied.
    if (!p.apply) return;
    view.tuning[marker] = p.proposal;
    if (view.selected === marker) showControls();
    await sendTuning(Object.assign({ marker }, p.proposal));
  } catch (e) {
    $('propose-msg').textContent = `no proposal: ${e.message}`;
    $('propose-msg').className = 'msg bad';
  } finally {
    document.body.dataset.proposals = Number(document.body.dataset.proposals) + 1;
  }
}

async function onSave(anyway) {
  $('save-anyway').hidden = true;
  try {
    const body = { path: view.state.config };
    if (anyway === true) body.anyway = true;
    const r = await api('/api/save', body);
    $('save-msg').textContent = r.message;
    $('save-msg').className = 'msg ok';
  } catch (e) {
    $('save-msg').textContent = e.message;
    $('save-msg').className = 'msg bad';
    // A marker not seen: the operator may save anyway (it is out of view on purpose).
    $('save-anyway').hidden = e.field !== 'anyway';
  } finally {
    document.body.dataset.saves = Number(document.body.dataset.saves) + 1;
  }
}

// ---- run view --------------------------------------------------------------------------

const SVG = 'http://www.w3.org/2000/svg';

function svg(name, attrs, text) {
  const e = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

// |e| against iteration, both axes from 0, a point per iteration.
function drawPlot(history) {
  const plot = $('run-plot');
  plot.replaceChildren();
  const [W, H, L, B, T, R] = [400, 220, 40, 24, 10, 10];
  plot.appendChild(svg('rect', { x: L, y: T, width: W - L - R, height: H - T - B, class: 'frame' }));
  if (!history.length) {
    plot.appendChild(svg('text', { x: W / 2, y: H / 2, 'text-anchor': 'middle' }, 'no iterations yet'));
    return;
  }
  const maxI = Math.max(1, ...history.map((p) => p[0]));
  const maxE = Math.max(1, ...history.map((p) => p[1]));
  const sx = (i) => L + (W - L - R) * i / maxI;
  const sy = (e) => H - B - (H - T - B) * e / maxE;
  const d = history.map((p, k) => `${k ? 'L' : 'M'}${sx(p[0]).toFixed(1)},${sy(p[1]).toFixed(1)}`).join(' ');
  plot.appendChild(svg('path', { d, class: 'line' }));
  for (const p of history) {
    plot.appendChild(svg('circle', { cx: sx(p[0]).toFixed(1), cy: sy(p[1]).toFixed(1), r: 2.5, class: 'point' }));
  }
  plot.appendChild(svg('text', { x: L - 4, y: T + 10, 'text-anchor': 'end' }, fmt(maxE, 0)));
  plot.appendChild(svg('text', { x: L - 4, y: H - B, 'text-anchor': 'end' }, '0'));
  plot.appendChild(svg('text', { x: W - R, y: H - 6, 'text-anchor': 'end' }, `iteration ${maxI}`));
  plot.appendChild(svg('text', { x: L, y: H - 6 }, '0'));
}

function drawRun() {
  const r = view.run;
  const c = $('run-canvas');
  const ctx = c.getContext('2d');
  if (!r || !r.snapshot || !view.runFrame) {
    ctx.fillStyle = '#222';
    ctx.fillRect(0, 0, c.width, c.height);
    return;
  }
  const s = r.snapshot;
  if (c.width !== s.width || c.height !== s.height) { c.width = s.width; c.height = s.height; }
  ctx.drawImage(view.runFrame, 0, 0);
  // The feed carries each marker's centroid and area: a circle of that area, and a cross.
  for (const m of MARKERS) {
    const v = s.markers[m];
    if (!v || !v.point) continue;
    const p = v.point;
    ctx.strokeStyle = v.colour;
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.arc(p.cx + 0.5, p.cy + 0.5, Math.max(3, Math.sqrt(p.area / Math.PI)), 0, 2 * Math.PI);
    ctx.stroke();
    ctx.lineWidth = 1;
    cross(ctx, p.cx + 0.5, p.cy + 0.5, 6);
    ctx.fillStyle = v.colour;
    ctx.font = '12px sans-serif';
    ctx.fillText(`${m} ${p.area}`, p.cx + Math.sqrt(p.area / Math.PI) + 4, p.cy - 4);
  }
}

let runShown = -1;
const RUN_STATUS_CLASS = { running: 'ok', converged: 'ok', stopped: 'ok', failed: 'bad', lost: 'bad' };
let runFailed = false;

async function pollRun() {
  try {
    // A long poll: the server answers when there is something newer than what is shown.
    const r = await api(runShown < 0 ? '/api/run' : `/api/run?after=${runShown}`);
    if (r.updates !== runShown) {
      if (r.snapshot && r.snapshot.image) view.runFrame = await loadImage(r.snapshot.image);
      view.run = r;
      runShown = r.updates;
      const s = r.snapshot;
      $('run-servo').textContent = r.connected ? `running (${r.socket})` : 'not running';
      $('run-status').textContent = r.status;
      // A converged or cleanly stopped run is not an error; a fault or a lost feed is.
      $('run-status').className = `msg ${RUN_STATUS_CLASS[r.outcome] || ''}`;
      $('run-state').textContent = s ? s.state : '–';
      $('run-iteration').textContent = s ? s.iteration : '–';
      $('run-error').textContent = s && s.error_px !== null ? fmt(s.error_px, 2) : '–';
      $('run-command').textContent = s && s.command ? s.command : '–';
      $('run-frame').textContent = s ? s.frame_seq : '–';
      $('run-result').textContent = r.result || '–';
      drawRun();
      drawPlot(r.history);
      document.body.dataset.runUpdates = r.updates;
    }
    runFailed = false;
  } catch (e) {
    runFailed = true;
    $('run-status').textContent = `console unreachable: ${e.message}`;
  } finally {
    setTimeout(pollRun, runFailed ? RUN_RETRY_MS : 0);
  }
}

// ---- start -----------------------------------------------------------------------------

function showTab(name) {
  $('live-view').hidden = name !== 'live';
  $('run-view').hidden = name !== 'run';
  $('tab-live').classList.toggle('active', name === 'live');
  $('tab-run').classList.toggle('active', name === 'run');
  if (location.hash !== `#${name}`) history.replaceState(null, '', `#${name}`);
}

async function start() {
  const st = await api('/api/state');
  view.state = st;
  view.tuning = st.tuning.markers;
  $('about').textContent = `source: ${st.source} · config: ${st.config || 'none (save disabled)'} · feed: ${st.feed || 'none'}` +
    (token ? '' : ' · no token: changes are refused (open the address the console printed, with ?token=…)');
  $('save-target').textContent = st.config ? `into ${st.config}` : 'no --config: nothing to save to';
  $('save').disabled = !st.config;
  showControls();
  document.querySelectorAll('input[name="marker"]').forEach((r) => r.addEventListener('change', () => {
    view.selected = r.value;
    showControls();
  }));
  for (const [id] of SLIDERS) $(id).addEventListener('input', onControl);
  ['min-area', 'roi-on', 'roi-x0', 'roi-y0', 'roi-x1', 'roi-y1'].forEach((id) => $(id).addEventListener('change', onControl));
  ['show-masks', 'show-boxes', 'show-rois'].forEach((id) => $(id).addEventListener('change', drawLive));
  $('tuning').addEventListener('submit', (e) => e.preventDefault());
  $('live-canvas').addEventListener('click', onCanvasClick);
  $('live-canvas').addEventListener('mousemove', (ev) => readPixel(...canvasPixel(ev)));
  $('zoom').addEventListener('change', () => setZoom(Number($('zoom').value)));
  $('save').addEventListener('click', () => onSave(false));
  $('save-anyway').addEventListener('click', () => onSave(true));
  if (st.playback) {
    view.playback = st.playback;
    $('timeline').hidden = false;
    $('seek').max = st.playback.frames - 1;
    $('play').textContent = st.playback.playing ? 'pause' : 'play';
    $('play').addEventListener('click', () => playback({ playing: !view.playback.playing }));
    $('seek').addEventListener('input', () => { seeking = true; });
    $('seek').addEventListener('change', async () => {
      await playback({ playing: false, position: Number($('seek').value) });
      seeking = false;
    });
  }
  $('tab-live').addEventListener('click', () => showTab('live'));
  $('tab-run').addEventListener('click', () => showTab('run'));
  showTab(location.hash === '#run' ? 'run' : 'live');
  drawPlot([]);
  pollLive();
  pollRun();
}

start().catch((e) => { $('about').textContent = `the console does not answer: ${e.message}`; });
