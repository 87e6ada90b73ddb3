// binpick's operator page: one WebSocket to the binpick process that serves it, every message a
// whole topic's state ({"topic", "data"}) or a binary point cloud ("BPC1"). See
// control/src/ui_bridge.hpp for the topics and their keys.
import { View3D, POSTURE_COLOURS } from './view3d.js';

const token = new URLSearchParams(location.search).get('token') ?? '';
const $ = (id) => document.getElementById(id);
const body = document.body;

// What a test (or a curious operator in the console) can read.
const page = {
  topics: {},
  messages: 0,
  scanPoints: 0,
  detections: 0,
  robotUpdates: 0,
  lastAck: null,
  // The 3D view's frame rate while it turns (frames per second over `ms`).
  fps(ms = 3000) {
    return view.measureFps(ms);
  },
};
window.binpick = page;

const view = new View3D($('view'));
let socket = null;

function withToken(url) {
  return token ? `${url}${url.includes('?') ? '&' : '?'}token=${encodeURIComponent(token)}` : url;
}

function connect() {
  const ws = new WebSocket(withToken(`ws://${location.host}/ws`));
  ws.binaryType = 'arraybuffer';
  ws.onopen = () => setConnected(true);
  ws.onclose = () => {
    setConnected(false);
    setTimeout(connect, 1500);
  };
  ws.onmessage = (ev) => {
    ++page.messages;
    if (typeof ev.data === 'string') {
      const m = JSON.parse(ev.data);
      page.topics[m.topic] = m.data;
      (handlers[m.topic] ?? (() => {}))(m.data);
    } else {
      onCloud(ev.data);
    }
  };
  socket = ws;
}

function setConnected(on) {
  const c = $('conn');
  c.textContent = on ? 'live' : 'offline';
  c.className = `conn ${on ? 'on' : 'off'}`;
  body.dataset.connected = String(on);
}

function onCloud(buffer) {
  const magic = new TextDecoder().decode(new Uint8Array(buffer, 0, 4));
  if (magic !== 'BPC1') return;
  const n = new DataView(buffer).getUint32(4, true);
  const positions = new Float32Array(buffer.slice(8, 8 + 12 * n));
  view.setCloud(positions);
  page.scanPoints = n;
  body.dataset.scanPoints = String(n);
  legend();
}

function legend() {
  const scan = page.topics.scan;
  const parts = [];
  if (scan) parts.push(`scan ${scan.scan}: ${scan.points_shown.toLocaleString()} of ${scan.points.toLocaleString()} points (${scan.cell_mm.toFixed(1)} mm cells)`);
  parts.push(`${page.detections} detections: ` + Object.entries(POSTURE_COLOURS)
    .map(([k, c]) => `<span style="color:#${c.toString(16).padStart(6, '0')}">■</span> ${k}`).join(' '));
  $('view-legend').innerHTML = parts.join('<br>');
}

const fmt = (v, digits = 0) => (v === null || v === undefined || Number.isNaN(v) ? '–' : Number(v).toFixed(digits));

function setCounter(key, text) {
  const el = document.querySelector(`#counters [data-key="${key}"]`);
  if (el) el.textContent = text;
}

function drawChart(times, mean = 0) {
  const canvas = $('chart');
  const g = canvas.getContext('2d');
  const w = canvas.width, h = canvas.height;
  g.clearRect(0, 0, w, h);
  g.fillStyle = '#8b93a1';
  g.font = '10px sans-serif';
  if (!times.length) {
    g.fillText('no pellet placed yet', 8, h / 2);
    return;
  }
  const max = Math.max(mean, ...times) * 1.1;
  const left = 28, bottom = h - 14, top = 6;
  const bw = (w - left - 4) / times.length;
  g.fillStyle = '#4f8ef7';
  times.forEach((t, i) => {
    const y = bottom - ((bottom - top) * t) / max;
    g.fillRect(left + i * bw, y, Math.max(1, bw - 1), bottom - y);
  });
  const my = bottom - ((bottom - top) * mean) / max;
  g.strokeStyle = '#f2b134';
  g.beginPath();
  g.moveTo(left, my);
  g.lineTo(w - 4, my);
  g.stroke();
  g.fillStyle = '#8b93a1';
  g.fillText(max.toFixed(0), 2, top + 8);
  g.fillText('0', 2, bottom);
  g.fillText(`mean ${mean.toFixed(2)} s`, left + 4, top + 8);
  g.fillText(`pellet 1 … ${times.length}`, left, h - 2);
}

function png(img, data) {
  img.src = `data:image/png;base64,${data.png_base64}`;
}

const handlers = {
  cell(c) {
    view.setCell(c);
    $('cell-name').textContent = c.name;
    $('mode').textContent = { twin: 'the twin', 'kuka-twin': 'the KUKA twin', cell: 'the cell', idle: 'the cell, idle' }[c.mode] ?? c.mode;
    body.dataset.mode = c.mode;
    const idle = c.mode === 'idle';
    $('btn-dry-run').hidden = !idle;
    for (const id of ['btn-pause', 'btn-resume', 'btn-stop']) $(id).hidden = idle;
    $('idle').hidden = !idle;
  },
  robot(r) {
    view.setRobot(r);
    ++page.robotUpdates;
  },
  scan() {
    legend();
  },
  detections(d) {
    view.setDetections(d.items);
    page.detections = d.items.length;
    body.dataset.detections = String(d.items.length);
    legend();
  },
  grasp(g) {
    view.setGrasp(g);
  },
  camera(c) {
    png($('camera'), c);
    $('camera-cap').textContent = `the boat from the camera home pose (frame ${c.frame_id})`;
  },
  tube(t) {
    png($('tube'), t);
    const svg = $('tube-overlay');
    svg.setAttribute('viewBox', `0 0 ${t.width_px} ${t.height_px}`);
    const m = t.mouth;
    svg.innerHTML = m.found
      ? `<circle cx="${m.centre_px[0]}" cy="${m.centre_px[1]}" r="${m.radius_px}" fill="none" stroke="${t.clear ? '#46c37b' : '#e5534b'}" stroke-width="2"/>` +
        `<circle cx="${m.centre_px[0]}" cy="${m.centre_px[1]}" r="2" fill="#f2b134"/>`
      : '';
    $('tube-cap').textContent = m.found
      ? `tube mouth at ${m.centre_mm[0].toFixed(1)}, ${m.centre_mm[1].toFixed(1)} mm (${m.offset_mm.toFixed(1)} mm off nominal): ${t.clear ? 'clear' : 'NOT clear'}`
      : `tube mouth not found: ${m.why_not}`;
  },
  state(s) {
    $('state').textContent = s.paused ? 'paused' : s.pause_requested ? `${s.state} (pausing)` : s.state;
    body.dataset.state = s.state;
    body.dataset.paused = String(s.paused);
    body.dataset.finished = String(s.finished);
    const c = s.counters;
    setCounter('pellets_left', c.pellets_left === null || c.pellets_left === undefined ? '–' : `${c.pellets_left}${c.pellets_left_estimated ? '?' : ''}`);
    for (const k of ['placed', 'attempts', 'picks', 'scans']) setCounter(k, fmt(c[k]));
    setCounter('cycle_s_mean', s.cycle_times_s.length ? fmt(s.cycle_s_mean, 2) : '–');
    setCounter('pellets_per_hour', s.cycle_times_s.length ? fmt(s.pellets_per_hour) : '–');
    setCounter('elapsed_s', fmt(s.elapsed_s));
    drawChart(s.cycle_times_s, s.cycle_s_mean);
    const banner = $('banner');
    if (s.finished && !s.cleared) {
      banner.hidden = false;
      banner.textContent = `Stopped: ${s.stop_reason}`;
    } else if (s.paused) {
      banner.hidden = false;
      banner.textContent = 'Paused: the arm holds still. Resume to go on.';
    } else {
      banner.hidden = true;
    }
    $('btn-pause').disabled = s.finished || s.pause_requested;
    $('btn-resume').disabled = s.finished || !s.pause_requested;
    $('btn-stop').disabled = s.finished;
  },
  log(l) {
    const el = $('log');
    const atEnd = el.scrollTop + el.clientHeight >= el.scrollHeight - 4;
    el.textContent = l.lines.join('\n');
    if (atEnd) el.scrollTop = el.scrollHeight;
  },
  ack(a) {
    page.lastAck = a;
    const banner = $('banner');
    banner.hidden = false;
    banner.textContent = `${a.control}: ${a.message}`;
  },
  idle(i) {
    const rows = Object.entries(i.devices).map(([k, d]) =>
      `<tr><td>${k}</td><td>${Object.entries(d).filter(([, v]) => v !== '').map(([kk, v]) => `${kk} ${v}`).join(', ')}</td></tr>`);
    $('devices').innerHTML = rows.join('');
    const dr = i.dry_run;
    $('btn-dry-run').disabled = dr.running;
    $('dry-run-output').textContent = dr.running ? 'dry run under way…'
      : dr.last ? `dry run ${dr.runs}: ${dr.last.ok ? 'every device answered' : 'NOT every device answered'}\n${dr.last.lines.join('\n')}` : '';
    body.dataset.dryRuns = String(dr.runs);
    body.dataset.dryRunning = String(dr.running);
  },
  report(r) {
    const rep = r.report;
    $('end').hidden = false;
    $('end-close').onclick = () => { $('end').hidden = true; };
    const ok = rep.success ?? rep.cleared;
    $('end-title').textContent = ok ? 'Boat cleared' : 'Not cleared';
    $('end-reason').textContent = rep.stop_reason ? `Stopped: ${rep.stop_reason}` : '';
    const rows = [
      ['pellets in the collector', rep.pellets_in_collector !== undefined ? `${rep.pellets_in_collector} of ${rep.pellets_initial}` : undefined],
      ['placed', rep.pellets_placed_by_controller], ['attempts', rep.attempts], ['picks', rep.picks],
      ['grasp success', rep.grasp_success !== undefined ? `${(100 * rep.grasp_success).toFixed(1)} %` : undefined],
      ['scans', rep.scans], ['lost', rep.pellets_lost], ['collisions', rep.collisions],
      ['cycle, s a pellet', rep.cycle_time_s_mean?.toFixed?.(2)],
      ['simulated, s', rep.sim_time_s?.toFixed?.(1)], ['wall, s', rep.wall_time_s?.toFixed?.(1)]];
    $('end-table').innerHTML = rows.filter(([, v]) => v !== undefined && v !== null)
      .map(([k, v]) => `<tr><td>${k}</td><td data-key="${k}">${v}</td></tr>`).join('');
    $('end-pictures').innerHTML = (r.pictures ?? []).filter((p) => p.endsWith('.png'))
      .map((p) => `<figure><img src="${withToken(`/api/output/${encodeURIComponent(p)}`)}" alt="${p}"><figcaption>${p}</figcaption></figure>`).join('');
    body.dataset.report = 'shown';
  },
};

for (const button of document.querySelectorAll('button[data-control]')) {
  button.addEventListener('click', () => {
    if (socket?.readyState === WebSocket.OPEN) socket.send(JSON.stringify({ control: button.dataset.control }));
  });
}

drawChart([]);
legend();
connect();
