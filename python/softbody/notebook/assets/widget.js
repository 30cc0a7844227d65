// The live widget's front end (anywidget ESM; cloth.js comes before it). A few times a
// second it tells the kernel how fast it paints (its animation frame rate) and how many
// frames it has drawn; the kernel sends frames at that rate, never more than a few
// ahead of what was drawn. Not a request per frame: each message to the kernel makes it
// busy and idle again, which JupyterLab shows, at a cost per message that held the
// widget to a few frames/s in headless Chromium. Keys and the mouse go to the kernel,
// which carries them out with the Qt viewer's Controller.
const PICK_RADIUS_PX = 18;
const REPORT_MS = 250; // how often the page reports its frame rate and frames drawn
const STATE_REFRESH_MS = 100; // the hidden state element's refresh (scripted tests)

function softbodyFloat32(view) {
  // a message's buffer may start at an offset that Float32Array cannot take
  const buf = view.buffer, off = view.byteOffset, len = view.byteLength;
  return off % 4 === 0
    ? new Float32Array(buf, off, len / 4)
    : new Float32Array(buf.slice(off, off + len));
}

function softbodyBytes(view) {
  return view ? new Uint8Array(view.buffer, view.byteOffset, view.byteLength) : null;
}

function render({ model, el }) {
  el.classList.add("softbody-cloth");
  const style = document.createElement("style");
  style.textContent = CLOTH_STYLE;
  el.appendChild(style);
  const stage = document.createElement("div");
  stage.className = "stage";
  stage.tabIndex = 0;
  stage.dataset.lmSuppressShortcuts = "true"; // JupyterLab: our keys, not its shortcuts
  stage.style.height = `${model.get("height")}px`;
  el.appendChild(stage);
  const view = new ClothView(stage, model.get("palette"), { renderer: model.get("renderer") });
  const readout = document.createElement("div");
  readout.className = "readout";
  stage.appendChild(readout);
  const words = new ClothReadout(readout);
  const state = document.createElement("span");
  state.className = "softbody-state";
  state.hidden = true;
  el.appendChild(state);
  let count = 0, received = 0, stated = -Infinity; // frames drawn, frames received
  el.dataset.mode = view.mode;
  // Where point (row, col) of the frame drawn last is, in metres and on the page (for
  // scripted tests).
  el.softbodyPoint = (row, col) => {
    const r = stage.getBoundingClientRect(), i = row * last.meta.cols + col;
    const world = [last.positions[2 * i], last.positions[2 * i + 1]];
    const [x, y] = view.worldToScreen(world[0], world[1]);
    return { world, page: [r.left + x, r.top + y] };
  };

  const queue = []; // frames received, not yet drawn: one per animation frame, two at most
  // (frames arrive unevenly; drawing only the newest would pass over every other one)
  let last = null; // the frame drawn last (mouse picks use its positions)
  const id = Math.random().toString(36).slice(2); // this view, among the widget's views
  let reported = -Infinity; // when the page last reported
  const painted = []; // times of the animation frames of the last second
  let visible = true;
  let alive = true;
  let drag = null; // [x, y] of the pointer while a point is held, to send
  const drawn = []; // times of the frames drawn in the last second

  model.on("msg:custom", (msg, buffers) => {
    if (msg.type !== "frame") return;
    received += 1;
    if (queue.length >= 2) queue.shift();
    queue.push({ meta: msg, positions: softbodyFloat32(buffers[0]), pinned: softbodyBytes(buffers[1]),
      broken: msg.torn ? softbodyBytes(buffers[2]) : null });
  });

  const rate = (times) => {
    const now = performance.now();
    while (times.length && now - times[0] > 1000) times.shift();
    return times.length > 1 ? ((times.length - 1) * 1000) / (now - times[0]) : 0;
  };
  const fps = () => rate(drawn);

  function show(f) {
    const m = f.meta;
    view.draw({ positions: f.positions, rows: m.rows, cols: m.cols, rest: m.rest,
      scale: m.scale, pinned: f.pinned, broken: f.broken, grab: m.grab,
      obstacles: m.obstacles, plain: m.plain });
    const esc = (s) => s.replace(/&/g, "&amp;").replace(/</g, "&lt;");
    let text = m.lines.map(esc).join("\n");
    if (m.legend) text += "\n" + clothLegend(model.get("palette"), ...m.legend);
    if (m.alert) text += `<div class="alert">${esc(m.alert)}</div>`;
    if (m.help) text += "\n\n" + model.get("help").map(esc).join("\n");
    words.set(text, m.paused);
    count += 1;
    const now = performance.now();
    if (now - stated > STATE_REFRESH_MS || m.paused) {
      // for scripted tests: on a hidden element, at most 10 times a second (a changed
      // attribute costs a style pass, JupyterLab's being large)
      stated = now;
      const s = state.dataset;
      s.t = String(m.t);
      s.wall = String(m.wall);
      s.gravity = m.gravity ? "on" : "off";
      s.paused = m.paused ? "1" : "0";
      s.fps = fps().toFixed(1);
      s.frames = String(count);
      s.received = String(received);
      if (m.grab) {
        const i = m.grab[0] * m.cols + m.grab[1];
        s.grabPoint = `${f.positions[2 * i]},${f.positions[2 * i + 1]}`;
        s.grabTarget = `${m.grab[2]},${m.grab[3]}`;
      } else {
        delete s.grabPoint;
        delete s.grabTarget;
      }
    }
  }

  function tick() {
    if (!alive) return;
    if (queue.length) {
      last = queue.shift();
      show(last);
      drawn.push(performance.now());
    }
    if (drag) {
      model.send({ type: "drag", x: drag[0], y: drag[1] });
      drag = null;
    }
    const now = performance.now();
    painted.push(now);
    if (visible && now - reported > REPORT_MS) {
      model.send({ type: "view", id, fps: rate(painted), received });
      reported = now;
    }
    requestAnimationFrame(tick);
  }

  const world = (ev) => {
    const r = stage.getBoundingClientRect();
    return view.screenToWorld(ev.clientX - r.left, ev.clientY - r.top);
  };
  let holding = false;
  stage.addEventListener("contextmenu", (ev) => ev.preventDefault());
  stage.addEventListener("pointerdown", (ev) => {
    stage.focus();
    const [x, y] = world(ev);
    const radius = PICK_RADIUS_PX / view.pixelsPerMetre();
    const pin = ev.button === 2 || ev.shiftKey;
    model.send({ type: "grab", x, y, radius, pin });
    holding = !pin;
    if (holding) stage.setPointerCapture(ev.pointerId);
    ev.preventDefault();
  });
  stage.addEventListener("pointermove", (ev) => {
    if (holding) drag = world(ev);
  });
  const release = () => {
    if (!holding) return;
    holding = false;
    drag = null;
    model.send({ type: "release" });
  };
  stage.addEventListener("pointerup", release);
  stage.addEventListener("pointercancel", release);
  stage.addEventListener("keydown", (ev) => {
    if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
    model.send({ type: "key", key: ev.key });
    ev.preventDefault();
    ev.stopPropagation();
  });

  const seen = new IntersectionObserver((entries) => {
    visible = entries.some((e) => e.isIntersecting);
  });
  seen.observe(el);
  requestAnimationFrame(tick);
  return () => {
    alive = false;
    seen.disconnect();
  };
}

export default { render };
