// The WebSocket link, in a worker: it keeps sending the stick values at KEEPALIVE_HZ even while
// the page's main thread is busy drawing (a slow software renderer can stall it for longer than
// the server's failsafe timeout), the way a transmitter keeps transmitting. If the page itself
// stops talking to the worker for PAGE_SILENT_S, the worker stops too and the server's failsafe
// takes over (a hung page must not keep flying the last command).
//
// page -> worker: {cmd: 'connect', url} | {cmd: 'send', msg} | {cmd: 'inputs', values, control}
//                 | {cmd: 'alive'}
// worker -> page: {ev: 'open'} | {ev: 'close'} | {ev: 'msg', data} (data: the parsed server frame)

const KEEPALIVE_HZ = 30;
const MIN_CHANGE_MS = 20;     // a change goes out at once, at most one batch per 20 ms
const PAGE_SILENT_S = 2;

let ws = null, url = null, retryMs = 500;
let values = {};              // input name -> its latest value
let lastSent = {};            // input name -> JSON of the value last sent
let control = false;
let pageSeen = 0;
let lastChange = 0, changeTimer = null;

function connect() {
  ws = new WebSocket(url);
  ws.onopen = () => { retryMs = 500; lastSent = {}; postMessage({ ev: 'open' }); };
  ws.onclose = () => {
    postMessage({ ev: 'close' });
    setTimeout(connect, retryMs);
    retryMs = Math.min(5000, retryMs * 2);
  };
  ws.onmessage = (e) => {
    let data;
    try { data = JSON.parse(e.data); } catch (err) { return; }
    // from the hello on, a controlling page is kept alive (pings until the page hands over its
    // stick values, which may take a moment while it loads the 3D view)
    if (data.type === 'hello') { control = data.role === 'control'; values = {}; lastSent = {}; pageSeen = performance.now(); }
    else if (data.type === 'status' && data.role) control = data.role === 'control';   // promoted
    postMessage({ ev: 'msg', data });
  };
}

function send(msg) { if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg)); }

/** Send every input whose value changed since it was last sent (or all: the keep-alive). */
function sendInputs(all) {
  if (!control) return;
  const names = Object.keys(values);
  for (const name of names) {
    const j = JSON.stringify(values[name]);
    if (all || j !== lastSent[name]) { send({ type: 'input', name, value: values[name] }); lastSent[name] = j; }
  }
  if (all && !names.length) send({ type: 'ping' });   // nothing to fly: keep the link alive
}

function changed() {
  const wait = lastChange + MIN_CHANGE_MS - performance.now();
  if (wait <= 0) { lastChange = performance.now(); sendInputs(false); return; }
  if (!changeTimer) {
    changeTimer = setTimeout(() => { changeTimer = null; lastChange = performance.now(); sendInputs(false); }, wait);
  }
}

setInterval(() => {
  if ((performance.now() - pageSeen) / 1000 < PAGE_SILENT_S) sendInputs(true);
}, 1000 / KEEPALIVE_HZ);

onmessage = (e) => {
  const m = e.data;
  pageSeen = performance.now();
  if (m.cmd === 'connect') { url = m.url; connect(); }
  else if (m.cmd === 'send') send(m.msg);
  else if (m.cmd === 'inputs') { control = m.control; values = m.values; changed(); }
};
