// blockrun edit: the block diagram of one level of a diagram file, drawn on an SVG canvas and
// edited through the server's /api endpoints (engine/live/editor.py). Every edit is an op of
// `blockrun edit --apply` (docs/editor.md); the server validates it with the engine and answers
// with the level's new model, so what the page shows is always what the file says.
"use strict";
(() => {
  const SVG = "http://www.w3.org/2000/svg";
  const HEADER = 30, PITCH = 18, PAD = 40;
  const query = new URLSearchParams(location.search);
  const token = query.get("token");
  // `selected`: the one block whose form is shown; `group`: the blocks selected together (two or more)
  const state = {level: query.get("level") || "", model: null, st: null, selected: null, group: new Set(), notice: "", busy: 0,
                 zoom: null, size: [0, 0]};
  const $ = (id) => document.getElementById(id);
  const canvas = $("canvas");

  // -- the server ---------------------------------------------------------------------------
  function url(path, params) {
    const q = new URLSearchParams(params || {});
    if (token) q.set("token", token);
    const s = q.toString();
    return path + (s ? "?" + s : "");
  }

  async function call(path, body) {
    state.busy++;
    const started = performance.now();
    try {
      const opts = body === undefined ? {} : {method: "POST", headers: {"Content-Type": "application/json"},
                                              body: JSON.stringify(Object.assign({level: state.level}, body))};
      const r = await fetch(body === undefined ? url(path, {level: state.level}) : url(path), opts);
      const data = await r.json();
      if (!r.ok) throw new Error(data.error || r.statusText);
      show(data);
      state.callMs = performance.now() - started;
      return data;
    } catch (err) {
      notice(String(err.message || err));
      throw err;
    } finally {
      state.busy--;
    }
  }

  const prefix = () => (state.level ? state.level + "/" : "");
  const apply = (ops, extra) => call("api/apply", Object.assign({ops}, extra || {}));

  function show(data) {
    if (data.model !== undefined) {
      state.model = data.model;
      state.crumbs = data.crumbs;
      state.level = data.model ? data.model.chain.join("/") : "";
    }
    if (data.state) state.st = data.state;
    if (data.refused) notice(data.refused);
    else if (data.note) notice(data.note, "info");
    else if (data.notes && data.notes.length) notice(data.notes.join("\n"), "info");
    else notice("");
    if (state.selected && state.model && !state.model.blocks.some((b) => b.name === state.selected)) state.selected = null;
    if (state.model) state.group = new Set([...state.group].filter((n) => state.model.blocks.some((b) => b.name === n)));
    if (state.group.size < 2) state.group.clear();
    render();
  }

  function notice(text, kind, actions) {
    const el = $("notice");
    state.notice = text;
    el.hidden = !text;
    el.className = kind || "";
    el.textContent = text;
    for (const [label, fn] of actions || []) {
      const b = document.createElement("button");
      b.textContent = label;
      b.dataset.testid = "notice-" + label.toLowerCase().replace(/\s+/g, "-");
      b.onclick = () => { notice(""); fn(); };
      el.append(b);
    }
  }

  // -- drawing ------------------------------------------------------------------------------
  function el(tag, attrs, parent) {
    const e = document.createElementNS(SVG, tag);
    for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
    if (parent) parent.append(e);
    return e;
  }

  const portY = (i) => HEADER + PITCH * i + PITCH / 2;
  const typeText = (p) => p.dtype ? `${p.dtype}${p.shape.length ? " (" + p.shape.join("×") + ")" : " scalar"}${p.unit ? " [" + p.unit + "]" : ""}` : "type unknown (the diagram does not compile)";
  const block = (name) => state.model.blocks.find((b) => b.name === name);

  function portAt(b, kind, port) {
    const list = kind === "in" ? b.inputs : b.outputs;
    const i = list.findIndex((p) => p.name === port);
    const y = i >= 0 ? portY(i) : b.h / 2;
    return [b.x + (kind === "in" ? 0 : b.w), b.y + y];
  }

  function wirePath(x1, y1, x2, y2, feedback, bottom, points) {
    if (!feedback && points && points.length && x2 > x1 + 20) {  // a long wire: through its waypoints between the blocks
      const seq = [[x1, y1], ...points, [x2, y2]];
      let d = `M${x1},${y1}`;
      for (let i = 1; i < seq.length; i++) {
        const [ax, ay] = seq[i - 1], [bx, by] = seq[i], dx = (bx - ax) / 2;
        d += ay === by ? ` L${bx},${by}` : ` C${ax + dx},${ay} ${bx - dx},${by} ${bx},${by}`;
      }
      return d;
    }
    if (!feedback && x2 > x1 + 20) {
      const dx = Math.max(30, (x2 - x1) / 2);
      return `M${x1},${y1} C${x1 + dx},${y1} ${x2 - dx},${y2} ${x2},${y2}`;
    }
    const low = bottom + 16;
    return `M${x1},${y1} H${x1 + 14} V${low} H${x2 - 14} V${y2} H${x2}`;
  }

  function drawWires(layer) {
    layer.replaceChildren();
    let loops = 0;  // each wire back against the flow runs at its own depth below the blocks
    for (const w of state.model.wires) {
      const a = block(w.from), b = block(w.to);
      if (!a || !b) continue;
      const [x1, y1] = portAt(a, "out", w.from_port);
      const [x2, y2] = portAt(b, "in", w.to_port);
      const back = w.feedback || x2 <= x1 + 20;
      const bottom = back ? below(x2 - 14, x1 + 14) + 8 * loops++ : 0;
      const points = a.placed || b.placed ? null : w.points;   // a block moved by hand: the waypoints no longer fit
      const p = el("path", {class: "wire" + (w.feedback ? " feedback" : ""), d: wirePath(x1, y1, x2, y2, w.feedback, bottom, points),
                            "data-testid": `wire-${w.to}-${w.to_port}`, "marker-end": "url(#arrow)"}, layer);
      el("title", {}, p).textContent = `${w.ref} → ${w.to}.${w.to_port}`;
    }
  }

  function below(xa, xb) {  // the lowest edge of the blocks between two x positions (a loop wire passes under them)
    let y = 0;
    for (const b of state.model.blocks) if (b.x < xb && b.x + b.w > xa) y = Math.max(y, b.y + b.h + 14);
    return y;
  }

  function keyParam(b) {
    if (b.subsystem) return typeof b.params.diagram === "string" ? b.params.diagram.split("/").pop() : "inline";
    // the first param that says something: not one passed through under its own name (Ms: Ms)
    for (const [k, v] of Object.entries(b.params)) {
      if (typeof v === "string" && k !== "diagram" && v.trim() !== k) return `${k}: ${v}`;
    }
    return "";
  }

  function render() {
    const started = performance.now();
    try { draw(); } finally { state.renderMs = performance.now() - started; }
  }

  function draw() {
    const m = state.model, st = state.st;
    $("file").textContent = st ? st.file : "";
    $("undo").disabled = !(st && st.can_undo);
    $("redo").disabled = !(st && st.can_redo);
    const status = $("status");
    status.textContent = !st ? "…" : (st.valid ? "valid" : "invalid") + (st.unsaved.length ? ", unsaved" : "");
    status.className = "badge " + (!st ? "" : !st.valid ? "invalid" : st.unsaved.length ? "unsaved" : "valid");
    renderCrumbs();
    renderErrors();
    canvas.replaceChildren();
    if (!m) return renderForm();
    const defs = el("defs", {}, canvas);
    const marker = el("marker", {id: "arrow", viewBox: "0 0 10 10", refX: 10, refY: 5, markerWidth: 7, markerHeight: 7,
                                 orient: "auto-start-reverse"}, defs);
    el("path", {d: "M0,0 L10,5 L0,10 z", class: "arrow"}, marker);
    const wires = el("g", {class: "wires"}, canvas);
    const bad = new Set(m.errors.map((e) => e.block).filter(Boolean));
    let w = 0, h = 0;
    for (const b of m.blocks) {
      w = Math.max(w, b.x + b.w); h = Math.max(h, b.y + b.h);
      drawBlock(b, bad.has(b.name));
    }
    state.size = [w + PAD * 3, h + PAD * 2];
    if (state.zoom === null) state.zoom = fitZoom();
    zoomTo(state.zoom);
    drawWires(wires);
    renderForm();
  }

  function drawBlock(b, bad) {
    const kind = b.subsystem ? " subsystem" : b.type === "Inport" ? " inport" : b.type === "Outport" ? " outport" : "";
    const g = el("g", {class: "block" + kind + (bad ? " error" : "") + (selection().includes(b.name) ? " selected" : ""),
                       transform: `translate(${b.x},${b.y})`, "data-testid": "block-" + b.name}, canvas);
    el("rect", {class: "box", width: b.w, height: b.h, rx: b.subsystem ? 6 : 3}, g);
    el("text", {class: "type", x: b.w / 2, y: 14, "text-anchor": "middle"}, g).textContent = b.type;
    const kp = keyParam(b);
    if (kp) el("text", {class: "param", x: b.w / 2, y: 26, "text-anchor": "middle"}, g).textContent = kp.length > 22 ? kp.slice(0, 21) + "…" : kp;
    el("text", {class: "name", x: b.w / 2, y: b.h + 13, "text-anchor": "middle"}, g).textContent = b.name;
    el("title", {}, g).textContent = `${b.name}: ${b.type}` + (bad ? "\n" + state.model.errors.map((e) => e.text).join("\n") : "");
    b.inputs.forEach((p, i) => drawPort(g, b, p, "in", i));
    b.outputs.forEach((p, i) => drawPort(g, b, p, "out", i));
    g.addEventListener("pointerdown", (ev) => startMove(ev, b, g));
    g.addEventListener("dblclick", () => { if (b.subsystem) openLevel(prefix() + b.name); });
  }

  function drawPort(g, b, p, kind, i) {
    const x = kind === "in" ? 0 : b.w;
    const pg = el("g", {class: `port ${kind}` + (kind === "in" && !p.wired ? " unwired" : ""),
                        transform: `translate(${x},${portY(i)})`, "data-testid": `port-${b.name}-${p.name}`,
                        "data-block": b.name, "data-port": p.name, "data-kind": kind}, g);
    el("circle", {r: 4}, pg);
    el("text", {x: kind === "in" ? 7 : -7, y: 3.5, "text-anchor": kind === "in" ? "start" : "end"}, pg).textContent = p.name;
    el("title", {}, pg).textContent = `${b.name}.${p.name} (${kind === "in" ? "input" : "output"}): ${typeText(p)}` +
      (kind === "in" && !p.wired ? "\nnot connected" : "");
    if (kind === "out") pg.addEventListener("pointerdown", (ev) => startWire(ev, b, p));
  }

  function renderCrumbs() {
    const nav = $("crumbs");
    nav.replaceChildren();
    (state.crumbs || []).forEach((c, i, all) => {
      if (i) { const s = document.createElement("span"); s.className = "sep"; s.textContent = "›"; nav.append(s); }
      const a = document.createElement(i === all.length - 1 ? "b" : "a");
      a.textContent = c.name;
      a.dataset.testid = "crumb-" + (c.level || "top");
      if (i < all.length - 1) a.onclick = () => openLevel(c.level);
      nav.append(a);
    });
  }

  function renderErrors() {
    const ul = $("errors");
    ul.replaceChildren();
    const list = state.model ? state.model.errors : (state.st && state.st.error ? [{text: state.st.error, block: ""}] : []);
    for (const e of list) {
      const li = document.createElement("li");
      li.textContent = e.text;
      if (e.block) { li.className = "here"; li.onclick = () => select(e.block); }
      ul.append(li);
    }
    if (!list.length) {
      const li = document.createElement("li");
      li.className = "dim";
      li.style.color = "#2a9d8f";
      li.textContent = state.st ? `none: the diagram validates (${state.st.validate_ms} ms)` : "";
      ul.append(li);
    }
  }

  // -- the form -----------------------------------------------------------------------------
  function field(form, label, value, testid, onset, placeholder, doc) {
    const row = document.createElement("div");
    row.className = "field";
    const l = document.createElement("label");
    l.textContent = label;
    if (doc) l.title = doc;
    const input = document.createElement("input");
    input.value = value === undefined || value === null ? "" : String(value);
    input.dataset.testid = testid;
    input.spellcheck = false;
    if (placeholder !== undefined && placeholder !== null) input.placeholder = String(placeholder);
    const commit = () => {  // once: Enter commits, and the redraw that removes the field must not send it again
      if (input.value === input.defaultValue) return;
      input.defaultValue = input.value;
      onset(input.value === "" ? null : input.value);
    };
    input.defaultValue = input.value;
    input.addEventListener("change", commit);
    input.addEventListener("keydown", (ev) => { if (ev.key === "Enter") { ev.preventDefault(); commit(); } });
    row.append(l, input);
    form.append(row);
  }

  function rowsField(form, f, rows, onset) {  // each element on its own line; the file keeps its comments
    const l = h("label", f.name + " (one element a line)");
    l.title = f.description || "";
    const area = document.createElement("textarea");
    area.value = area.defaultValue = rows.join("\n");
    area.rows = Math.min(12, rows.length + 1);
    area.spellcheck = false;
    area.dataset.testid = "param-" + f.name;
    const commit = () => {
      if (area.value === area.defaultValue) return;
      area.defaultValue = area.value;
      const lines = area.value.split("\n").map((t) => t.trim()).filter(Boolean);
      onset(lines.length ? "[" + lines.join(", ") + "]" : null);
    };
    area.addEventListener("change", commit);
    area.addEventListener("keydown", (ev) => { if (ev.key === "Enter" && (ev.ctrlKey || ev.metaKey)) { ev.preventDefault(); commit(); } });
    const row = h("div", "", "field rows");
    row.append(l, area);
    form.append(row);
  }

  function h(tag, text, cls) {
    const e = document.createElement(tag);
    e.textContent = text;
    if (cls) e.className = cls;
    return e;
  }

  function renderForm() {
    const form = $("form");
    form.replaceChildren();
    const m = state.model;
    if (!m) return;
    const b = state.selected && block(state.selected);
    const set = (path, value) => apply([{op: "set", path: prefix() + path, value}]);
    if (state.group.size) return groupForm(form);
    if (!b) {
      form.append(h("h3", `Parameters of ${m.chain.length ? m.chain.join("/") : m.name}`),
                  h("div", m.file + (m.chain.length ? " (the subsystem block's params override these)" : ""), "doc"));
      for (const [k, v] of Object.entries(m.params)) field(form, k, v, "param-" + k, (val) => set("params." + k, val));
      if (!m.chain.length) {
        form.append(h("h3", "Simulation"));
        const hints = {t_end: "end time [s]", dt: "base step [s]", solver: "euler, heun or rk4"};
        for (const k of ["t_end", "dt", "solver"]) field(form, k, m.simulation[k], "sim-" + k, (val) => set("simulation." + k, val), "", hints[k]);
        renderRecord(form, m);
        renderMetrics(form, m);
        renderPlots(form, m);
      }
      return;
    }
    form.append(h("h3", `${b.name} (${b.type})`), h("div", "expressions may use the level's params", "doc"));
    field(form, "name", b.name, "block-name", (val) => { if (val) renameBlock(b.name, val); },
          "", "renames the block and every reference to it");
    const del = h("button", "Delete block");
    del.dataset.testid = "delete";
    del.title = "delete the block (Delete); the inputs it fed stay unconnected";
    del.onclick = () => removeBlocks([b.name]);
    const dup = h("button", "Duplicate");
    dup.dataset.testid = "duplicate";
    dup.title = "a copy of the block, its parameters as written, its inputs unconnected";
    dup.onclick = () => addBlock(b.type, b.name + "_copy", b.params);
    form.append(del, " ", dup);
    recordButtons(form, b);
    for (const f of b.fields) {
      const v = b.params[f.name];
      if (f.name === "diagram" && v !== null && typeof v === "object") {
        form.append(h("div", "diagram: written inline (double-click the block to open it)", "doc"));
        continue;
      }
      if (v !== null && typeof v === "object") {
        form.append(h("div", f.name + ":", "doc"));
        for (const [k, kv] of Object.entries(v)) field(form, "  " + k, kv, `param-${f.name}.${k}`, (val) => set(`blocks.${b.name}.${f.name}.${k}`, val));
        continue;
      }
      if (b.rows && b.rows[f.name]) {   // a list written over lines: one row each, so a change is that row's
        rowsField(form, f, b.rows[f.name], (val) => set(`blocks.${b.name}.${f.name}`, val));
        continue;
      }
      const hint = (f.description || "") + (f.choices && f.choices.length ? ` (one of ${f.choices.join(", ")})` : "");
      field(form, f.name, v, "param-" + f.name, (val) => set(`blocks.${b.name}.${f.name}`, val),
            f.default !== undefined && f.default !== null ? JSON.stringify(f.default) : (f.required ? "required" : ""), hint);
    }
  }

  // -- the record list: the columns a run writes (top level), added, removed and reordered --
  function button(text, testid, title, onclick) {
    const b = h("button", text);
    b.dataset.testid = testid;
    b.title = title;
    b.onclick = onclick;
    return b;
  }

  function renderRecord(form, m) {
    form.append(h("h3", "Recorded signals"));
    const list = document.createElement("ol");
    list.className = "record";
    list.dataset.testid = "record";
    const n = m.record.length;
    m.record.forEach((r, i) => {
      const li = document.createElement("li");
      li.dataset.testid = "record-" + r.column;
      const label = h("span", r.column === r.signal ? r.column : `${r.column}: ${r.signal}`, "signal");
      label.title = `column ${r.column} of signals.csv: signal ${r.signal}` + (r.unit ? ` [${r.unit}]` : "");
      const move = (to) => apply([{op: "record_move", column: r.column, to}]);
      const up = button("↑", "record-up-" + r.column, "earlier in the record", () => move(i - 1));
      const down = button("↓", "record-down-" + r.column, "later in the record", () => move(i + 1));
      up.disabled = i === 0; down.disabled = i === n - 1;
      li.append(label, up, down, button("✕", "record-remove-" + r.column,
        "stop recording it (the plots of it go too)", () => apply([{op: "record_remove", column: r.column}])));
      list.append(li);
    });
    if (!n) list.append(h("li", "nothing is recorded yet", "dim"));
    form.append(list);
    const row = document.createElement("div");
    row.className = "record-add";
    const signal = document.createElement("input"), as = document.createElement("input");
    Object.assign(signal, {placeholder: "signal, e.g. quad.position", spellcheck: false});
    Object.assign(as, {placeholder: "column (optional)", spellcheck: false});
    signal.dataset.testid = "record-signal"; as.dataset.testid = "record-as";
    const add = () => { if (signal.value.trim()) recordAdd(signal.value.trim(), as.value.trim()); };
    for (const input of [signal, as]) input.addEventListener("keydown", (ev) => { if (ev.key === "Enter") add(); });
    row.append(signal, as, button("Add", "record-add", "record this signal (a run writes it as a column)", add));
    form.append(row);
  }

  // -- metrics and plots: `set` ops on metrics.NAME and plots.FIGURE...; the engine checks the columns --
  const setTop = (path, value, extra) => apply([{op: "set", path, value}], extra);
  const listOf = (text) => { const items = text.split(",").map((t) => t.trim()).filter(Boolean); return items.length ? items : null; };
  const shownList = (v) => (Array.isArray(v) ? v.join(", ") : v === undefined || v === null ? "" : String(v));
  const unitOf = (column) => { const r = state.model.record.find((c) => c.column === column.split("[")[0]); return (r && r.unit) || "-"; };

  function addRow(form, testid, placeholders, label, title, onadd) {  // inputs and a button that adds what they say
    const row = h("div", "", "add-row");
    const inputs = placeholders.map((ph, i) => {
      const input = document.createElement("input");
      Object.assign(input, {placeholder: ph, spellcheck: false});
      input.dataset.testid = `${testid}-${i}`;
      input.addEventListener("keydown", (ev) => { if (ev.key === "Enter") go(); });
      return input;
    });
    const go = () => { const values = inputs.map((i) => i.value.trim()); if (values.every(Boolean)) onadd(...values); };
    row.append(...inputs, button(label, testid, title, go));
    form.append(row);
  }

  function renderMetrics(form, m) {
    form.append(h("h3", "Metrics"));
    const doc = "one number per run from the recorded signals, e.g. rms(z - z_d); empty removes it";
    for (const [name, text] of Object.entries(m.metrics)) field(form, name, text, "metric-" + name, (val) => setTop("metrics." + name, val), "", doc);
    if (!Object.keys(m.metrics).length) form.append(h("div", "no metrics yet", "dim"));
    addRow(form, "metric-add", ["name", "expression, e.g. max(z)"], "Add", "add a metric (refused with the engine's message if it reads no recorded column)",
           (name, text) => setTop("metrics." + name, text, {refuse_invalid: true}));
  }

  function renderPlots(form, m) {
    form.append(h("h3", "Plots"));
    for (const f of m.plots) {
      const at = "plots." + f.name;
      const head = h("div", "", "figure-head");
      head.append(h("b", f.name), ` (${f.kind})`,
                  button("✕", `plot-remove-${f.name}`, "remove this figure", () => setTop(at, null)));
      form.append(head);
      field(form, "title", f.title, `plot-${f.name}-title`, (val) => setTop(at + ".title", val));
      if (f.kind !== "time") {
        for (const k of f.kind === "xyz" ? ["x", "y", "z", "unit"] : ["x", "y", "unit"]) {
          field(form, k, f[k], `plot-${f.name}-${k}`, (val) => setTop(`${at}.${k}`, val), "", k === "unit" ? "the axes' unit" : "a record column");
        }
        continue;
      }
      f.panels.forEach((p, i) => {
        const sub = h("div", `panel ${i + 1} `, "doc panel-head");
        sub.append(button("✕", `plot-${f.name}-${i}-remove`, "remove this panel", () => setTop(`${at}.panels.${i}`, null)));
        form.append(sub);
        const list = (k, doc) => field(form, "  " + k, shownList(p[k]), `plot-${f.name}-${i}-${k}`,
                                        (val) => setTop(`${at}.panels.${i}.${k}`, val === null ? null : listOf(val)), "", doc);
        list("signals", "record columns drawn against time, separated by commas (x[2]: one element)");
        list("commanded", "the set point of each signal, drawn dashed (as many as signals; empty: none)");
        for (const k of ["label", "unit"]) field(form, "  " + k, p[k], `plot-${f.name}-${i}-${k}`, (val) => setTop(`${at}.panels.${i}.${k}`, val));
      });
      addRow(form, `plot-${f.name}-add-panel`, ["signals of a new panel"], "Add panel", "a panel drawing these columns (its unit: the first one's)",
             (signals) => setTop(`${at}.panels.${f.panels.length}`, {signals: listOf(signals), unit: unitOf((listOf(signals) || [""])[0])}, {refuse_invalid: true}));
    }
    if (!m.plots.length) form.append(h("div", "no plots yet: a run shows the record signals", "dim"));
    addRow(form, "plot-add", ["figure name", "signals, e.g. z, z_d"], "Add figure", "a figure with one panel of these columns",
           (name, signals) => setTop("plots." + name, {title: name, panels: [{signals: listOf(signals), unit: unitOf((listOf(signals) || [""])[0])}]}, {refuse_invalid: true}));
  }

  function recordAdd(signal, column) {
    const op = {op: "record_add", signal};
    if (column) op.as = column;
    return apply([op], {refuse_invalid: true});
  }

  function recordButtons(form, b) {  // record an output of the selected block (at any level, by its path)
    const path = state.level ? state.level.split("/") : [];
    const row = h("div", "record: ", "doc");
    row.dataset.testid = "record-outputs";
    for (const p of b.outputs) {
      const signal = [...path, b.name].join(".") + (b.outputs.length === 1 && !b.subsystem ? "" : "." + p.name);
      const column = [...path, b.name].join("_") + (b.outputs.length === 1 ? "" : "_" + p.name);
      const done = !path.length && state.model.record.some((r) => r.signal === signal || r.signal === `${b.name}.${p.name}`);
      const btn = button(p.name, `record-port-${p.name}`, `record ${signal} as column ${column}`, () => recordAdd(signal, column));
      btn.disabled = done;
      row.append(btn, " ");
    }
    if (b.outputs.length) form.append(row);
  }

  function groupForm(form) {  // several blocks selected: what they share, delete
    const names = selection();
    form.append(h("h3", `${names.length} blocks selected`), h("div", names.join(", "), "doc"),
                h("div", "drag one of them to move them all; Shift-click a block to add it or take it out", "doc"));
    form.append(button(`Delete ${names.length} blocks`, "delete", "delete them all (Delete), as one edit", () => removeBlocks(names)));
  }

  async function renameBlock(name, val, others) {  // other diagrams using this file: the user chooses
    state.selected = val;
    const op = {op: "rename_block", name: prefix() + name, new: val};
    if (others) op.others = others;
    const r = await apply([op]);
    if (r.refused && r.refused.includes("which other diagrams use too")) {
      state.selected = name;
      notice(r.refused, "", [["Rename there too", () => renameBlock(name, val, "update")],
                             ["Rename here only", () => renameBlock(name, val, "leave")]]);
    }
  }

  async function removeBlocks(names, others) {  // one apply: one step of undo
    const selected = state.selected, group = new Set(state.group);
    state.selected = null;
    state.group.clear();
    const r = await apply(names.map((name) => Object.assign({op: "delete_block", name: prefix() + name},
                                                            others ? {others} : {})));
    if (r.refused && r.refused.includes("which other diagrams use too")) {  // as for a rename: the user chooses
      state.selected = selected;
      state.group = group;
      render();   // the blocks stay selected while the question is open
      notice(r.refused, "", [["Delete there too", () => removeBlocks(names, "update")],
                             ["Delete here only", () => removeBlocks(names, "leave")]]);
    }
  }

  const selection = () => (state.group.size ? [...state.group] : state.selected ? [state.selected] : []);

  function select(name, additive) {  // no redraw: a double-click's second click must find the same element
    if (additive && name) {
      const now = new Set(selection());
      if (now.has(name)) now.delete(name); else now.add(name);
      state.group = now.size > 1 ? now : new Set();
      state.selected = now.size === 1 ? [...now][0] : null;
    } else {
      state.group = new Set();
      state.selected = name;
    }
    const b = state.selected && block(state.selected);
    if (b) showReference(b.type);
    const chosen = new Set(selection());
    for (const g of canvas.querySelectorAll("g.block")) g.classList.toggle("selected", chosen.has(g.dataset.testid.slice(6)));
    renderForm();
  }

  function selectInside(x1, y1, x2, y2) {  // Shift-drag on the background: the blocks the rectangle touches
    const [ax, bx, ay, by] = [Math.min(x1, x2), Math.max(x1, x2), Math.min(y1, y2), Math.max(y1, y2)];
    const inside = state.model.blocks.filter((b) => b.x < bx && b.x + b.w > ax && b.y < by && b.y + b.h > ay).map((b) => b.name);
    select(null);
    for (const name of inside) select(name, true);
  }

  // -- pointer gestures ---------------------------------------------------------------------
  function svgPoint(ev) {  // client pixels -> canvas units (the zoom undone)
    const r = canvas.getBoundingClientRect();
    return [(ev.clientX - r.left) / state.zoom, (ev.clientY - r.top) / state.zoom];
  }

  function fitZoom() {  // the whole level in view, never enlarged, never below a third
    const wrap = $("canvas-wrap");
    return Math.max(1 / 3, Math.min(1, (wrap.clientWidth - 4) / state.size[0], (wrap.clientHeight - 4) / state.size[1]));
  }

  function zoomTo(z) {
    state.zoom = z;
    const [w, h] = state.size;
    canvas.setAttribute("viewBox", `0 0 ${w} ${h}`);
    canvas.setAttribute("width", Math.round(w * z));
    canvas.setAttribute("height", Math.round(h * z));
    $("zoom").textContent = Math.round(z * 100) + "%";
  }

  function startMove(ev, b, g) {
    if (ev.button !== 0 || ev.target.closest(".port.out")) return;
    ev.preventDefault();
    const [px, py] = svgPoint(ev);
    const additive = ev.shiftKey || ev.ctrlKey || ev.metaKey;
    // dragging a block of the group moves the group; any other block moves alone
    const moving = (state.group.has(b.name) && !additive ? selection() : [b.name]).map((n) => {
      const m = block(n);
      return {b: m, x0: m.x, y0: m.y, g: canvas.querySelector(`g.block[data-testid="block-${n}"]`)};
    });
    const own = moving.find((m) => m.b === b);
    let moved = false;
    const move = (e) => {
      const [qx, qy] = svgPoint(e);
      for (const m of moving) {
        m.b.x = Math.max(0, Math.round(m.x0 + qx - px)); m.b.y = Math.max(0, Math.round(m.y0 + qy - py));
        m.g.setAttribute("transform", `translate(${m.b.x},${m.b.y})`);
      }
      moved = moved || Math.abs(b.x - own.x0) + Math.abs(b.y - own.y0) > 3;
      drawWires(canvas.querySelector("g.wires"));
    };
    const up = () => {
      window.removeEventListener("pointermove", move);
      window.removeEventListener("pointerup", up);
      if (moved) apply(moving.map((m) => ({op: "move", name: prefix() + m.b.name, x: m.b.x, y: m.b.y})));
      else select(b.name, additive);
    };
    window.addEventListener("pointermove", move);
    window.addEventListener("pointerup", up);
  }

  function startWire(ev, b, p) {
    if (ev.button !== 0) return;
    ev.preventDefault();
    ev.stopPropagation();
    const [x1, y1] = portAt(b, "out", p.name);
    const line = el("path", {class: "wire pending"}, canvas);
    let target = null;
    const move = (e) => {
      const [x2, y2] = svgPoint(e);
      line.setAttribute("d", wirePath(x1, y1, x2, y2, false, y2));
      const hit = document.elementFromPoint(e.clientX, e.clientY);
      const port = hit && hit.closest(".port.in");
      if (target && target !== port) target.classList.remove("target");
      target = port;
      if (target) target.classList.add("target");
    };
    const up = (e) => {
      window.removeEventListener("pointermove", move);
      window.removeEventListener("pointerup", up);
      move(e);
      line.remove();
      if (!target) return;
      const from = b.outputs.length === 1 && !b.subsystem ? b.name : `${b.name}.${p.name}`;
      apply([{op: "connect", from, to: `${prefix()}${target.dataset.block}.${target.dataset.port}`}], {refuse_invalid: true});
    };
    window.addEventListener("pointermove", move);
    window.addEventListener("pointerup", up);
  }

  // -- commands -----------------------------------------------------------------------------
  function openLevel(level) {
    state.level = level;
    state.selected = null;
    state.zoom = null;
    const q = new URLSearchParams(location.search);
    if (level) q.set("level", level); else q.delete("level");
    history.replaceState(null, "", "?" + q.toString());
    return call("api/model");
  }

  async function save(allowInvalid) {
    const r = await call("api/save", {allow_invalid: !!allowInvalid});
    if (r.refused === "invalid") notice(r.message, "", [["Save anyway", () => save(true)]]);
    else if (r.refused === "changed_on_disk") notice(r.message, "", [["Reload", () => call("api/reload", {})]]);
    else if (r.refused) notice(r.message);
    else notice(r.saved.length ? "saved " + r.saved.join(", ") + " (backup: .bak)" : "nothing to save", "info");
  }

  // -- export: the level as drawn, as a standalone SVG (the canvas's styles inlined) or a PNG --
  let diagramCss = "";
  fetch("static/edit.css").then((r) => r.text()).then((t) => { diagramCss = t.slice(t.indexOf("/* the diagram */")); });

  function svgText() {
    const [w, h] = state.size;
    const clone = canvas.cloneNode(true);
    for (const [k, v] of [["xmlns", SVG], ["width", w], ["height", h], ["viewBox", `0 0 ${w} ${h}`]]) clone.setAttribute(k, v);
    const style = document.createElementNS(SVG, "style");
    style.textContent = "svg { font-family: system-ui, sans-serif; } " + diagramCss;
    const bg = document.createElementNS(SVG, "rect");
    for (const [k, v] of [["width", w], ["height", h], ["fill", "#fff"]]) bg.setAttribute(k, v);
    clone.prepend(style, bg);
    return new XMLSerializer().serializeToString(clone);
  }

  function download(blob, ext) {
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    const top = state.st ? state.st.file.split("/").pop().replace(/\.ya?ml$/, "") : state.model.name;  // the file opened
    a.download = `${top}${state.level ? "-" + state.level.replace(/\//g, "-") : ""}.${ext}`;
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 10000);
  }

  function exportPng() {  // drawn at twice the canvas size, for sharp text
    const img = new Image();
    img.onload = () => {
      const c = document.createElement("canvas");
      [c.width, c.height] = [state.size[0] * 2, state.size[1] * 2];
      const ctx = c.getContext("2d");
      ctx.scale(2, 2);
      ctx.drawImage(img, 0, 0);
      c.toBlob((blob) => download(blob, "png"), "image/png");
    };
    img.src = "data:image/svg+xml;charset=utf-8," + encodeURIComponent(svgText());
  }

  $("export-svg").onclick = () => download(new Blob([svgText()], {type: "image/svg+xml"}), "svg");
  $("export-png").onclick = exportPng;
  // -- the library: every registered block, by family; a click adds one to this level --------
  async function loadPalette() {
    const r = await fetch(url("api/palette"));
    const blocks = (await r.json()).blocks;
    const list = $("palette");
    const search = $("palette-search");
    const draw = () => {
      const q = search.value.trim().toLowerCase();
      list.replaceChildren();
      let family = "";
      for (const b of blocks) {
        if (q && !(b.type.toLowerCase().includes(q) || b.summary.toLowerCase().includes(q) || b.family.includes(q))) continue;
        if (b.family !== family) { family = b.family; list.append(h("div", family, "family")); }
        const item = h("div", b.type, "item");
        item.title = b.summary;
        item.addEventListener("mouseenter", () => showReference(b.type));
        item.dataset.testid = "palette-" + b.type;
        item.onclick = () => addBlock(b.type);
        list.append(item);
      }
    };
    search.addEventListener("input", draw);
    draw();
  }

  function addBlock(type, base, params) {  // a free name (gain1, gain2, ...; x_copy, x_copy2) below the blocks
    const names = new Set(state.model.blocks.map((b) => b.name));
    const stem = base || type.toLowerCase();
    let n = 1;
    const free = () => stem + (base && n === 1 ? "" : n);
    while (names.has(free())) n++;
    const name = free();
    const y = state.model.blocks.reduce((low, b) => Math.max(low, b.y + b.h + 40), 20);
    state.selected = name;
    const add = {op: "add_block", name: prefix() + name, type};
    if (params && Object.keys(params).length) add.params = params;
    apply([add, {op: "move", name: prefix() + name, x: 20, y}]);
  }

  // -- run: the diagram as edited, through blockrun run's runner; its plots, or its record signals --
  const COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"];

  function runStatus(text, failed) {
    const el = $("run-status");
    el.textContent = text;
    el.className = failed ? "failed" : "";
  }

  async function run() {
    $("results").hidden = false;
    $("figures").replaceChildren();
    $("run").disabled = true;
    $("run-stop").disabled = false;
    runStatus("running…");
    state.run = null;
    state.busy++;
    try {
      const body = JSON.stringify({t_end: $("run-t-end").value.trim(), backend: $("run-backend").value});
      const r = await fetch(url("api/run"), {method: "POST", headers: {"Content-Type": "application/json"}, body});
      const data = await r.json();
      if (!r.ok) throw new Error(data.error || r.statusText);
      showRun(data.run);
    } catch (err) {
      runStatus(String(err.message || err), true);
    } finally {
      state.busy--;
      $("run").disabled = false;
      $("run-stop").disabled = true;
    }
  }

  function showRun(res) {
    state.run = res;
    const ok = res.status === "ok";
    const summary = res.steps !== undefined
      ? `${res.status}: ${res.steps} steps to t = ${res.t_final} s in ${res.wall_s} s; wrote ${res.out}/` : res.status;
    runStatus(summary + (res.message ? "\n" + res.message : "") + (res.note ? "\n" + res.note : ""), !ok);
    const box = $("figures");
    for (const f of res.figures || []) {
      const img = document.createElement("img");
      img.src = f.png;
      img.alt = img.title = f.name;
      img.dataset.testid = "figure-" + f.name;
      box.append(img);
    }
    for (const c of res.charts || []) box.append(chart(c));
  }

  function chart(c) {  // one record column against time: a line per element, its range on the axis
    const W = 560, H = 170, L = 56, R = 10, T = 18, B = 24;
    const svg = el("svg", {class: "chart", width: W, height: H, "data-testid": "chart-" + c.column});
    const all = c.values.flat().filter((v) => v !== null);
    let lo = Math.min(...all), hi = Math.max(...all);
    if (!all.length) { lo = -1; hi = 1; } else if (lo === hi) { lo -= 1; hi += 1; }
    const t0 = c.time[0] || 0, t1 = c.time[c.time.length - 1] || 1;
    const x = (t) => L + (W - L - R) * (t - t0) / ((t1 - t0) || 1);
    const y = (v) => T + (H - T - B) * (hi - v) / (hi - lo);
    el("rect", {class: "axis", x: L, y: T, width: W - L - R, height: H - T - B}, svg);
    el("text", {x: L, y: 12}, svg).textContent = c.column + (c.unit ? ` [${c.unit}]` : "") +
      (c.labels.length > 1 ? "  (" + c.labels.join(", ") + ")" : "");
    el("text", {x: L - 4, y: T + 8, "text-anchor": "end"}, svg).textContent = hi.toPrecision(3);
    el("text", {x: L - 4, y: H - B, "text-anchor": "end"}, svg).textContent = lo.toPrecision(3);
    el("text", {x: L, y: H - 8}, svg).textContent = t0.toPrecision(3);
    el("text", {x: W - R, y: H - 8, "text-anchor": "end"}, svg).textContent = `${t1.toPrecision(3)} s`;
    c.values.forEach((vals, j) => {
      const pts = vals.map((v, i) => (v === null ? null : `${x(c.time[i]).toFixed(1)},${y(v).toFixed(1)}`)).filter(Boolean);
      el("polyline", {points: pts.join(" "), stroke: COLOURS[j % COLOURS.length]}, svg);
    });
    return svg;
  }

  async function fly() {
    const r = await call("api/fly", {});
    const f = r.fly;
    if (f.url) {
      window.open(f.url, "_blank");
      notice(`blockrun fly ${f.started ? "started" : "is running"}: ${f.url}\n(the same as: ${f.command})`, "info");
    } else {
      notice(f.message, "", [["Copy the command", () => navigator.clipboard && navigator.clipboard.writeText(f.command)]]);
    }
  }

  $("run").onclick = run;
  $("run-stop").onclick = () => fetch(url("api/run/stop"), {method: "POST", headers: {"Content-Type": "application/json"}, body: "{}"});
  $("results-close").onclick = () => { $("results").hidden = true; };
  $("fly").onclick = fly;

  // -- a block type's reference text (its docs/blocks page), for the palette and the selected block --
  const references = {};
  async function showReference(type) {
    const pre = $("reference");
    if (!type) { pre.hidden = true; return; }
    if (!references[type]) {
      const r = await fetch(url("api/reference", {type}));
      const data = await r.json();
      references[type] = data.text || `${data.error}${data.hint ? "\n" + data.hint : ""}`;
    }
    pre.textContent = references[type];
    pre.dataset.type = type;
    pre.hidden = false;
  }

  $("save").onclick = () => save(false);
  $("fit").onclick = () => zoomTo(fitZoom());
  $("zoom-in").onclick = () => zoomTo(Math.min(2, state.zoom * 1.25));
  $("zoom-out").onclick = () => zoomTo(Math.max(0.2, state.zoom / 1.25));
  $("undo").onclick = () => call("api/undo", {});
  $("redo").onclick = () => call("api/redo", {});
  canvas.addEventListener("pointerdown", (ev) => {  // the background: deselect, and drag to pan (Shift: select)
    if (ev.target !== canvas || ev.button !== 0) return;
    select(null);
    if (ev.shiftKey) return startBand(ev);
    const wrap = $("canvas-wrap");
    const [x0, y0, left, top] = [ev.clientX, ev.clientY, wrap.scrollLeft, wrap.scrollTop];
    const move = (e) => { wrap.scrollLeft = left - (e.clientX - x0); wrap.scrollTop = top - (e.clientY - y0); };
    const up = () => { window.removeEventListener("pointermove", move); window.removeEventListener("pointerup", up); };
    window.addEventListener("pointermove", move);
    window.addEventListener("pointerup", up);
  });
  function startBand(ev) {
    ev.preventDefault();
    const [x1, y1] = svgPoint(ev);
    const band = el("rect", {class: "band", x: x1, y: y1, width: 0, height: 0}, canvas);
    const move = (e) => {
      const [x2, y2] = svgPoint(e);
      for (const [k, v] of [["x", Math.min(x1, x2)], ["y", Math.min(y1, y2)], ["width", Math.abs(x2 - x1)], ["height", Math.abs(y2 - y1)]]) band.setAttribute(k, v);
    };
    const up = (e) => {
      window.removeEventListener("pointermove", move);
      window.removeEventListener("pointerup", up);
      band.remove();
      const [x2, y2] = svgPoint(e);
      selectInside(x1, y1, x2, y2);
    };
    window.addEventListener("pointermove", move);
    window.addEventListener("pointerup", up);
  }

  $("canvas-wrap").addEventListener("wheel", (ev) => {  // Ctrl + wheel zooms; the wheel alone scrolls
    if (!ev.ctrlKey) return;
    ev.preventDefault();
    zoomTo(Math.min(2, Math.max(0.2, state.zoom * (ev.deltaY < 0 ? 1.1 : 1 / 1.1))));
  }, {passive: false});
  window.addEventListener("keydown", (ev) => {
    if (ev.target.tagName === "INPUT" || ev.target.tagName === "TEXTAREA") return;  // a field's own undo
    const key = ev.key.toLowerCase();
    if ((key === "delete" || key === "backspace") && selection().length) { ev.preventDefault(); return removeBlocks(selection()); }
    if (!(ev.ctrlKey || ev.metaKey)) return;
    if (key === "z" && !ev.shiftKey) { ev.preventDefault(); call("api/undo", {}); }
    else if (key === "y" || (key === "z" && ev.shiftKey)) { ev.preventDefault(); call("api/redo", {}); }
    else if (key === "s") { ev.preventDefault(); save(false); }
  });

  window.blockrun = {editor: {
    errors: () => (state.model ? state.model.errors.map((e) => e.text) : state.st && state.st.error ? [state.st.error] : []),
    notice: () => state.notice,
    level: () => state.level,
    zoom: () => state.zoom,
    idle: () => state.busy === 0 && state.model !== null,
    model: () => state.model,
    run: () => state.run,
    selection: () => selection(),
    renderMs: () => state.renderMs,   // the last redraw of the canvas and the form [ms]
    callMs: () => state.callMs,       // the last request, from sent to its answer drawn [ms]
    state: () => state.st,
  }};
  const t0 = performance.now();
  call("api/model").then(() => { window.blockrun.editor.loadMs = performance.now() - t0; });
  loadPalette();
})();
