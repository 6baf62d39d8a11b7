// pivot's browser GUI: live images, camera-frame teleoperation, capture / gallery / view graph, execute,
// STOP, live plots and the simulator controls. Talks only to the HTTP API documented in docs/gui.md.
import uPlot from '/vendor/uplot/uPlot.esm.js';

const $ = (id) => document.getElementById(id);

// ---------------------------------------------------------------------------------------------------------
// Connection: token (sessionStorage), control lease (a secret the server issues at claim; one controlling
// client at a time), fetch wrapper, and the control WebSocket (twists, STOP, dead-man heartbeat).
let lease = '';
let token = new URLSearchParams(location.search).get('token') || sessionStorage.getItem('pivot-token') || '';
let tokenDialogOpen = false;

function showTokenDialog() {
  if (tokenDialogOpen) return;
  tokenDialogOpen = true;
  $('token-dialog').showModal();
  $('token-input').focus();
}
$('token-form').addEventListener('submit', () => {
  token = $('token-input').value.trim();
  sessionStorage.setItem('pivot-token', token);
  tokenDialogOpen = false;
  startStreams();
  claimControl();
  setupSimControls();
  refreshGraph();
});

class ApiError extends Error {
  constructor(status, body) {
    super(body?.error || `HTTP ${status}`);
    this.status = status;
    this.body = body;
  }
}

async function api(path, { method = 'GET', body } = {}) {
  const headers = {};
  if (lease) headers['X-Pivot-Lease'] = lease;
  const sentToken = token;
  if (sentToken) headers.Authorization = `Bearer ${sentToken}`;
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  const response = await fetch(path, {
    method, headers, body: body === undefined ? undefined : JSON.stringify(body), cache: 'no-store',
  });
  let data = null;
  const type = response.headers.get('Content-Type') || '';
  if (type.includes('application/json')) data = await response.json();
  // Ask again only if the token now in use was refused (not for requests sent before it was entered).
  if (response.status === 401 && sentToken === token) showTokenDialog();
  if (!response.ok) throw new ApiError(response.status, data);
  return data;
}

function withToken(path) {
  return token ? `${path}${path.includes('?') ? '&' : '?'}token=${encodeURIComponent(token)}` : path;
}

// The control socket: twists and STOP go here first (no request queue, no connection set-up), with a
// heartbeat every 100 ms while this page holds the lease; the server stops motion when it goes silent
// or closes. HTTP STOP stays as the fallback when the socket is not open.
let socket = null;
let socketTimer = null;
function openSocket() {
  if (socket && socket.readyState <= WebSocket.OPEN) return;
  const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
  socket = new WebSocket(withToken(`${scheme}://${location.host}/api/ws`));
  socket.addEventListener('message', (event) => {
    let message = null;
    try { message = JSON.parse(event.data); } catch { return; }
    if (message.type === 'stopped' && message.reason === 'heartbeat_lost') say('Motion stopped: the control link went quiet.', true);
    if (message.type === 'reply' && message.status >= 400) {
      say(`teleoperation: ${message.body?.error || message.status}`, true);
      if (message.status === 409) { controlling = false; renderControl(); }
      releaseAll(false);
    }
  });
  socket.addEventListener('close', () => { socket = null; setTimeout(openSocket, 1000); });
  if (!socketTimer) {
    socketTimer = setInterval(() => {
      if (controlling && lease && socket?.readyState === WebSocket.OPEN) socket.send(JSON.stringify({ type: 'heartbeat', lease }));
    }, 100);
  }
}
function socketSend(message) {
  if (socket?.readyState !== WebSocket.OPEN) return false;
  socket.send(JSON.stringify(message));
  return true;
}

function say(text, isError = false) {
  const el = $('message');
  el.textContent = text;
  el.classList.toggle('error', isError);
}

async function act(label, path, body) {
  try {
    const data = await api(path, { method: 'POST', body: body ?? {} });
    if (data?.message) say(data.message);
    return data;
  } catch (e) {
    say(`${label}: ${e.message}`, true);
    return null;
  }
}

// ---------------------------------------------------------------------------------------------------------
// Live images: one MJPEG stream each, JPEG-encoded once per frame on the server for all viewers.
function startStreams() {
  $('live').src = withToken(`/api/stream/endoscope.mjpg?v=${Date.now()}`);
  $('overview').src = withToken(`/api/stream/overview.mjpg?v=${Date.now()}`);
}
for (const id of ['live', 'overview']) {
  // A dropped stream (server restart, network) is re-opened after a second.
  $(id).addEventListener('error', () => setTimeout(startStreams, 1000));
}

// ---------------------------------------------------------------------------------------------------------
// Control lease: this page controls when no one else does; others are view-only (STOP works for all).
let controlling = false;
async function claimControl() {
  try {
    const data = await api('/api/control/claim', { method: 'POST', body: {} });
    lease = data.lease;
    controlling = true;
    openSocket();
  } catch (e) {
    controlling = false;
    if (e.status === 409) say('Another client is controlling: this page is view-only (STOP still works).');
  }
  renderControl();
}
function renderControl(holder) {
  $('control-text').textContent = controlling ? 'controlling' : (holder ? 'view-only (another client controls)' : 'view-only');
  $('control').classList.toggle('controlling', controlling);
  $('take-control').hidden = controlling;
  document.body.classList.toggle('view-only', !controlling);
}
$('take-control').addEventListener('click', claimControl);

// ---------------------------------------------------------------------------------------------------------
// Teleoperation in the camera frame, the authors' keys (docs/method.md §teleoperation): w/s = ω_x ±, a/d = ω_y ∓,
// ←/→ = ω_z ∓, ↑/↓ = v_z ±. Move while held, stop on release; the twist is re-sent every 50 ms so the
// server's 0.2 s dead-man keeps it alive only while this page is alive.
const ANGULAR = 0.1;   // rad/s (the authors' 0.1)
const LINEAR = 0.01;   // m/s along the optical axis (the authors' 0.1 scaled for a 1:1 simulated abdomen)
const KEY_TWIST = {    // index into [v_x, v_y, v_z, ω_x, ω_y, ω_z], sign, scale
  w: [3, +1, ANGULAR], s: [3, -1, ANGULAR],
  a: [4, -1, ANGULAR], d: [4, +1, ANGULAR],
  ArrowLeft: [5, -1, ANGULAR], ArrowRight: [5, +1, ANGULAR],
  ArrowUp: [2, +1, LINEAR], ArrowDown: [2, -1, LINEAR],
};
const held = new Set();
let lastSentZero = true;
let twistTimer = null;

function currentTwist() {
  const twist = [0, 0, 0, 0, 0, 0];
  const speed = Number($('speed').value);
  for (const key of held) {
    const [index, sign, scale] = KEY_TWIST[key];
    twist[index] += sign * scale * speed;
  }
  return twist;
}

async function sendTwist() {
  const twist = currentTwist();
  const zero = twist.every((x) => x === 0);
  if (zero && lastSentZero) return;
  lastSentZero = zero;
  if (socketSend({ type: 'twist', lease, twist })) return;
  try {
    await api('/api/twist', { method: 'POST', body: { twist } });
  } catch (e) {
    say(`teleoperation: ${e.message}`, true);
    if (!zero) releaseAll(false);
  }
}

function pressKey(key) {
  if (!(key in KEY_TWIST) || held.has(key)) return;
  held.add(key);
  document.querySelector(`.key[data-key="${key}"]`)?.classList.add('held');
  sendTwist();
  if (!twistTimer) twistTimer = setInterval(sendTwist, 50);
}
function releaseKey(key) {
  if (!held.delete(key)) return;
  document.querySelector(`.key[data-key="${key}"]`)?.classList.remove('held');
  sendTwist();
  if (held.size === 0 && twistTimer) { clearInterval(twistTimer); twistTimer = null; }
}
function releaseAll(send = true) {
  for (const key of [...held]) {
    held.delete(key);
    document.querySelector(`.key[data-key="${key}"]`)?.classList.remove('held');
  }
  if (twistTimer) { clearInterval(twistTimer); twistTimer = null; }
  if (send) sendTwist();
}

function isTyping(event) {
  const t = event.target;
  return t instanceof HTMLInputElement || t instanceof HTMLSelectElement || t instanceof HTMLTextAreaElement;
}
window.addEventListener('keydown', (event) => {
  if (isTyping(event) || tokenDialogOpen) return;
  if (event.key === ' ' || event.key === 'Escape') { event.preventDefault(); stop(); return; }
  if (event.key in KEY_TWIST) {
    event.preventDefault();
    if (!event.repeat) pressKey(event.key);
  }
});
window.addEventListener('keyup', (event) => {
  if (event.key in KEY_TWIST) { event.preventDefault(); releaseKey(event.key); }
});
window.addEventListener('blur', () => releaseAll());
document.addEventListener('visibilitychange', () => { if (document.hidden) releaseAll(); });

for (const button of document.querySelectorAll('.key')) {
  const key = button.dataset.key;
  button.addEventListener('pointerdown', (e) => { e.preventDefault(); button.setPointerCapture(e.pointerId); pressKey(key); });
  for (const type of ['pointerup', 'pointercancel', 'lostpointercapture']) button.addEventListener(type, () => releaseKey(key));
}

// ---------------------------------------------------------------------------------------------------------
// STOP: always visible, always sent (no lease needed), also on Space / Esc; over the socket and HTTP.
async function stop() {
  releaseAll(false);
  // Both ways at once: the socket is quickest, HTTP works when the socket is down.
  socketSend({ type: 'stop' });
  try {
    await api('/api/stop', { method: 'POST', body: {} });
    say('Stopped.');
  } catch (e) {
    say(`STOP: ${e.message}`, true);
  }
}
$('stop').addEventListener('click', stop);

// ---------------------------------------------------------------------------------------------------------
// Capture, gallery, view graph, execute.
let selectedView = -1;
let graph = { views: [], edges: [] };
let graphVersion = -1;
let lastState = null;

$('capture').addEventListener('click', async () => {
  const data = await act('Capture', '/api/capture');
  if (data) { selectedView = data.vertex; say(`Captured view ${data.vertex}.`); refreshGraph(); }
});
$('execute').addEventListener('click', async () => {
  if (selectedView < 0) return;
  const data = await act('Execute', '/api/execute', { target: selectedView });
  if (data) say(`Servoing to view ${selectedView} along ${data.path.join(' → ')}.`);
});
$('clear-fault').addEventListener('click', () => act('Clear fault', '/api/clear_fault'));
$('save-graph').addEventListener('click', async () => {
  const data = await act('Save graph', '/api/graph/save');
  if (data) say(`Saved ${data.views} views to ${data.dir}.`);
});
$('load-graph').addEventListener('click', async () => {
  const data = await act('Load graph', '/api/graph/load');
  if (data) { say(`Loaded ${data.views} views from ${data.dir}.`); refreshGraph(); }
});

function selectView(id) {
  selectedView = id;
  $('selected-label').textContent = id >= 0 ? `view ${id}` : '–';
  $('execute').disabled = id < 0;
  if (id >= 0) {
    $('selected-image').src = withToken(`/api/views/${id}.png`);
    const view = graph.views.find((v) => v.id === id);
    $('selected-info').textContent = view
      ? `view ${id} of ${graph.views.length}, captured at t = ${view.capture_time_s.toFixed(1)} s`
      : `view ${id}`;
  }
  for (const el of document.querySelectorAll('.thumb')) el.classList.toggle('selected', Number(el.dataset.id) === id);
  drawGraph();
}

async function refreshGraph() {
  try {
    graph = await api('/api/graph');
  } catch { return; }
  graphVersion = graph.version;
  const gallery = $('gallery');
  const have = new Set([...gallery.children].map((el) => Number(el.dataset.id)));
  const ids = new Set(graph.views.map((v) => v.id));
  for (const el of [...gallery.children]) if (!ids.has(Number(el.dataset.id))) el.remove();
  for (const view of graph.views) {
    if (have.has(view.id) && gallery.querySelector(`[data-id="${view.id}"]`).dataset.version === String(graph.version)) continue;
    gallery.querySelector(`[data-id="${view.id}"]`)?.remove();
    const figure = document.createElement('figure');
    figure.className = 'thumb';
    figure.dataset.id = view.id;
    figure.dataset.version = graph.version;
    figure.title = `view ${view.id}`;
    const img = document.createElement('img');
    img.src = withToken(`/api/views/${view.id}.png?v=${graph.version}`);
    img.alt = `view ${view.id}`;
    const caption = document.createElement('figcaption');
    caption.textContent = view.id;
    figure.append(img, caption);
    figure.addEventListener('click', () => selectView(view.id));
    gallery.append(figure);
  }
  $('view-count').textContent = `(${graph.views.length})`;
  if (!ids.has(selectedView)) selectedView = graph.views.length ? graph.views[graph.views.length - 1].id : -1;
  selectView(selectedView);
}

function drawGraph() {
  const svg = $('graph');
  const ns = 'http://www.w3.org/2000/svg';
  svg.replaceChildren();
  const n = graph.views.length;
  const position = new Map();
  graph.views.forEach((view, i) => {
    const angle = Math.PI + (2 * Math.PI * i) / n;  // the root on the left, then round
    position.set(view.id, n === 1 ? [0, 0] : [Math.cos(angle), Math.sin(angle)]);
  });
  const state = lastState || {};
  const path = state.state === 'servoing' ? (state.path || []) : [];
  const onPath = new Set();
  for (let i = 0; i + 1 < path.length; ++i) onPath.add(`${Math.min(path[i], path[i + 1])}-${Math.max(path[i], path[i + 1])}`);
  for (const edge of graph.edges) {
    const [x1, y1] = position.get(edge.a) || [0, 0];
    const [x2, y2] = position.get(edge.b) || [0, 0];
    const line = document.createElementNS(ns, 'line');
    Object.entries({ x1, y1, x2, y2 }).forEach(([k, v]) => line.setAttribute(k, v));
    line.setAttribute('class', onPath.has(`${Math.min(edge.a, edge.b)}-${Math.max(edge.a, edge.b)}`) ? 'edge path' : 'edge');
    const title = document.createElementNS(ns, 'title');
    title.textContent = `${edge.a} – ${edge.b}: ${edge.inliers} inliers`;
    line.append(title);
    svg.append(line);
  }
  for (const view of graph.views) {
    const [x, y] = position.get(view.id);
    const g = document.createElementNS(ns, 'g');
    g.setAttribute('class', 'vertex');
    g.dataset.id = view.id;
    const circle = document.createElementNS(ns, 'circle');
    circle.setAttribute('cx', x); circle.setAttribute('cy', y); circle.setAttribute('r', 0.16);
    const classes = ['node'];
    if (view.id === state.current_vertex) classes.push('current');
    if (view.id === state.target_vertex && ['servoing', 'converged', 'aborted'].includes(state.state)) classes.push('target');
    if (path.includes(view.id)) classes.push('on-path');
    if (view.id === selectedView) classes.push('selected');
    circle.setAttribute('class', classes.join(' '));
    const label = document.createElementNS(ns, 'text');
    label.setAttribute('x', x); label.setAttribute('y', y + 0.06);
    label.textContent = view.id;
    g.append(circle, label);
    g.addEventListener('click', () => selectView(view.id));
    svg.append(g);
  }
}

// ---------------------------------------------------------------------------------------------------------
// Simulator controls.
async function setupSimControls() {
  let sim;
  try { sim = await api('/api/sim'); } catch { return; }
  const row = $('instruments');
  row.replaceChildren('instruments:');
  for (const instrument of sim.instruments || []) {
    const group = document.createElement('span');
    group.className = 'instrument';
    group.append(`${instrument.name} `);
    for (const [action, text] of [['insert', 'insert'], ['retract', 'retract'], ['move', 'move']]) {
      const button = document.createElement('button');
      button.type = 'button';
      button.textContent = text;
      button.dataset.instrument = instrument.index;
      button.addEventListener('click', () => act(`instrument ${instrument.name}`, '/api/sim/instrument',
        { index: instrument.index, action }));
      group.append(button);
    }
    row.append(group);
  }
  if (sim.graph_dir) $('graph-dir').textContent = sim.graph_dir;
}
for (const button of document.querySelectorAll('[data-phantom]')) {
  button.addEventListener('click', () => act('phantom', '/api/sim/phantom', { action: button.dataset.phantom }));
}

// ---------------------------------------------------------------------------------------------------------
// Live plots (uPlot): RCM deviation, MPD and task-error norm against simulated time, last 60 s.
const HISTORY = 600;
const series = { t: [], rcm: [], mpd: [], ev: [], ew: [] };
function makePlot(el, title, lines) {
  return new uPlot({
    title, width: 360, height: 150, legend: { show: true },
    scales: { x: { time: false } },
    axes: [{ label: 't [s]', size: 30 }, { size: 50 }],
    series: [{}, ...lines.map(([label, stroke]) => ({ label, stroke, width: 1.5, spanGaps: false }))],
  }, [[], ...lines.map(() => [])], el);
}
const plots = {
  rcm: makePlot($('plot-rcm'), 'RCM deviation', [['‖x_trocar − x_RCM‖ [mm]', '#c0392b']]),
  mpd: makePlot($('plot-mpd'), 'MPD to next view', [['MPD [px]', '#2471a3']]),
  task: makePlot($('plot-task'), 'Task error (filtered)', [['‖e_v‖ [mm]', '#7d3c98'], ['‖e_ω‖ [mrad]', '#229954']]),
};
function pushSample(s) {
  if (series.t.length && s.time_s <= series.t[series.t.length - 1]) return;
  const ev = Math.hypot(...s.task_error.slice(0, 3)) * 1e3;
  const ew = Math.hypot(...s.task_error.slice(3, 6)) * 1e3;
  series.t.push(s.time_s); series.rcm.push(s.rcm_deviation_m * 1e3);
  series.mpd.push(s.mpd_px >= 0 ? s.mpd_px : null); series.ev.push(ev); series.ew.push(ew);
  for (const k of Object.keys(series)) if (series[k].length > HISTORY) series[k].shift();
  plots.rcm.setData([series.t, series.rcm]);
  plots.mpd.setData([series.t, series.mpd]);
  plots.task.setData([series.t, series.ev, series.ew]);
}

// The servo's options beyond the paper, as the server runs them (none: the paper's servo, nothing shown).
function renderServoOptions(s) {
  const o = s.servo_options || {};
  const parts = [];
  if (o.trocar_following) parts.push('trocar following');
  if (o.breathing_compensation) {
    let state = '';
    if (!s.ventilator) state = ' (no ventilator)';
    else if (o.breathing_compensating) state = ' (active)';
    parts.push(`breathing compensation${state}`);
  }
  const el = $('servo-options');
  el.textContent = parts.join(' · ');
  el.hidden = parts.length === 0;
}

// ---------------------------------------------------------------------------------------------------------
// State polling (10 Hz). Also keeps this page's control lease alive.
const STATE_TEXT = {
  idle: 'idle', manual: 'manual', servoing: 'servoing', converged: 'converged', aborted: 'aborted', fault: 'FAULT',
};
async function poll() {
  let s;
  try {
    s = await api('/api/state');
  } catch {
    $('state-name').textContent = 'disconnected';
    return;
  }
  lastState = s;
  const el = $('state');
  el.className = `state state-${s.state}`;
  el.dataset.state = s.state;
  $('state-name').textContent = STATE_TEXT[s.state] || s.state;
  let detail = '';
  if (s.state === 'servoing') detail = `→ view ${s.target_vertex} (next ${s.path[s.path_index] ?? '–'}, MPD ${s.mpd_px >= 0 ? s.mpd_px.toFixed(1) : '–'} px)`;
  else if (s.state === 'converged') detail = `at view ${s.current_vertex}`;
  else if (s.reason !== 'none') detail = `— ${s.reason_text}`;
  $('state-reason').textContent = detail;
  $('qd').textContent = s.velocity.qd_norm.toFixed(3);
  $('velocity').classList.toggle('moving', s.velocity.moving);
  $('fps').textContent = `${s.camera.fps.toFixed(0)} frames/s`;
  renderServoOptions(s);
  const holder = s.control.held && !s.control.you;
  if (controlling !== s.control.you) { controlling = s.control.you; }
  renderControl(holder);
  $('clear-fault').hidden = s.state !== 'fault';
  pushSample(s);
  if (s.graph_version !== graphVersion) await refreshGraph();
  else drawGraph();
}

startStreams();
claimControl();
setupSimControls();
refreshGraph();
setInterval(poll, 100);
