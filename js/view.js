// The view: shows the frames the kernel streams, turns pointer input into camera messages, reports its size.
// The kernel owns the camera; the view sends only relative moves (orbit, zoom, pan), batched per animation
// frame, so nothing here has to agree with the kernel's camera state.

const ORBIT_DEG_PER_PX = 0.4;
const WHEEL_ZOOM_PER_PX = 0.0015;

function make(tag, className, props = {}) {
  const node = document.createElement(tag);
  if (className) node.className = className;
  return Object.assign(node, props);
}

export function createView({ model, sender }) {
  const view = make("div", "sline-view", { tabIndex: 0, title: "drag: orbit · right/shift-drag: pan · wheel: zoom · double-click: fit" });
  const img = make("img", "sline-frame", { alt: "sline-widget view", draggable: false });
  const message = make("div", "sline-message", { hidden: true, title: "click to hide" });
  const handle = make("div", "sline-resize", { title: "drag to resize the view" });
  view.append(img, message, handle);

  // -- size: the trait size, narrowed by the cell; the kernel renders what is shown × devicePixelRatio ----
  function applySize() {
    view.style.width = `${model.get("width")}px`;
    view.style.height = `${model.get("height")}px`;
  }
  let reported = "";
  let resizeTimer = 0;
  function reportSize() {
    const width = view.clientWidth, height = view.clientHeight, ratio = window.devicePixelRatio || 1;
    if (!width || !height) return; // not laid out (a hidden tab)
    const key = `${width}x${height}@${ratio}`;
    if (key === reported) return;
    reported = key;
    sender.send("resize", { width, height, pixel_ratio: ratio });
  }
  const observer = new ResizeObserver(() => {
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(reportSize, reported ? 80 : 0);
  });
  observer.observe(view);
  let ratioQuery = null;
  function watchRatio() {
    ratioQuery?.removeEventListener("change", onRatio);
    ratioQuery = window.matchMedia(`(resolution: ${window.devicePixelRatio || 1}dppx)`);
    ratioQuery.addEventListener("change", onRatio);
  }
  function onRatio() {
    reportSize();
    watchRatio();
  }
  watchRatio();

  // -- frames: show each, then acknowledge it (the kernel keeps at most max_unacked in flight) --------------
  const pending = new Map(); // input id → time of the first pointer event folded into it
  let url = null;
  async function showFrame() {
    const bytes = model.get("frame");
    if (!bytes || !bytes.byteLength) return;
    const seq = model.get("frame_seq");
    const format = model.get("frame_format");
    const info = model.get("frame_info") || {};
    const arrived = performance.now();
    const next = URL.createObjectURL(new Blob([bytes], { type: `image/${format}` }));
    img.src = next;
    try {
      await img.decode();
    } catch {
      URL.revokeObjectURL(next); // superseded by a newer frame before it was decoded
      sender.send("ack", { seq, format, latencies: [] });
      return;
    }
    await new Promise((resolve) => requestAnimationFrame(resolve));
    if (url) URL.revokeObjectURL(url);
    url = next;
    const shown = performance.now();
    const latencies = [];
    const input = info.input;
    if (input && input.view === sender.view) {
      for (const [id, t] of pending) {
        if (id <= input.id) {
          latencies.push(shown - t);
          pending.delete(id);
        }
      }
    }
    view.dataset.frameSeq = String(seq); // hooks for tests and the benchmark
    view.dataset.frameFormat = format;
    // the kernel's clock and this one are the same machine's only when both run on it; the kernel drops
    // nonsense values
    const transit = info.sent_at ? performance.timeOrigin + arrived - info.sent_at : null;
    sender.send("ack", { seq, format, latencies, shown_ms: shown, transit_ms: transit, display_ms: shown - arrived });
  }

  function showError() {
    const text = model.get("error");
    message.textContent = text;
    message.hidden = !text;
  }
  message.addEventListener("click", () => (message.hidden = true));

  // -- input: batched per animation frame, sent as relative moves --------------------------------------------
  const batch = { daz: 0, del: 0, zoom: 1, dx: 0, dy: 0, t: null };
  let raf = 0;
  let lastFlush = -Infinity;
  function queue(event, change) {
    if (batch.t === null) batch.t = event.timeStamp || performance.now();
    batch.daz += change.daz || 0;
    batch.del += change.del || 0;
    batch.zoom *= change.zoom || 1;
    batch.dx += change.dx || 0;
    batch.dy += change.dy || 0;
    if (raf) return;
    // the first move after a pause goes at once; later ones are merged per animation frame
    if (performance.now() - lastFlush > 20) flush();
    else raf = requestAnimationFrame(flush);
  }
  function flush() {
    raf = 0;
    lastFlush = performance.now();
    const t = batch.t;
    const now = performance.timeOrigin + performance.now();
    const sent = [];
    if (batch.daz || batch.del)
      sent.push(sender.send("orbit", { d_azimuth: batch.daz, d_elevation: batch.del, interacting: true, sent_at: now }));
    if (batch.zoom !== 1) sent.push(sender.send("zoom", { factor: batch.zoom, interacting: true, sent_at: now }));
    if (batch.dx || batch.dy) sent.push(sender.send("pan", { dx: batch.dx, dy: batch.dy, interacting: true, sent_at: now }));
    for (const id of sent) pending.set(id, t);
    Object.assign(batch, { daz: 0, del: 0, zoom: 1, dx: 0, dy: 0, t: null });
  }

  const pointers = new Map();
  let mode = null;
  function pair() {
    const [a, b] = [...pointers.values()];
    return { dist: Math.hypot(a.x - b.x, a.y - b.y) || 1, x: (a.x + b.x) / 2, y: (a.y + b.y) / 2 };
  }
  function onDown(e) {
    if (e.target === handle || e.button === 1) return;
    view.setPointerCapture(e.pointerId);
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
    mode = pointers.size >= 2 ? "pinch" : e.button === 2 || e.shiftKey ? "pan" : "orbit";
    view.focus({ preventScroll: true });
    e.preventDefault();
  }
  function onMove(e) {
    const p = pointers.get(e.pointerId);
    if (!p) return;
    const h = view.clientHeight || 1;
    if (mode === "pinch" && pointers.size >= 2) {
      const before = pair();
      p.x = e.clientX;
      p.y = e.clientY;
      const after = pair();
      queue(e, { zoom: after.dist / before.dist, dx: (after.x - before.x) / h, dy: (after.y - before.y) / h });
      return;
    }
    const dx = e.clientX - p.x, dy = e.clientY - p.y;
    p.x = e.clientX;
    p.y = e.clientY;
    if (!dx && !dy) return;
    if (mode === "pan") queue(e, { dx: dx / h, dy: dy / h });
    else queue(e, { daz: -dx * ORBIT_DEG_PER_PX, del: dy * ORBIT_DEG_PER_PX });
  }
  function onUp(e) {
    pointers.delete(e.pointerId);
    if (pointers.size === 1 && mode === "pinch") mode = "orbit";
    if (!pointers.size) mode = null;
  }
  function onWheel(e) {
    e.preventDefault();
    const unit = e.deltaMode === 1 ? 16 : e.deltaMode === 2 ? view.clientHeight : 1;
    // ctrl+wheel is a trackpad pinch in Chromium and Firefox
    queue(e, { zoom: Math.exp(-e.deltaY * unit * (e.ctrlKey ? 10 : 1) * WHEEL_ZOOM_PER_PX) });
  }
  const onFit = () => sender.send("fit", {});
  const noMenu = (e) => e.preventDefault();

  view.addEventListener("pointerdown", onDown);
  view.addEventListener("pointermove", onMove);
  view.addEventListener("pointerup", onUp);
  view.addEventListener("pointercancel", onUp);
  view.addEventListener("wheel", onWheel, { passive: false });
  view.addEventListener("dblclick", onFit);
  view.addEventListener("contextmenu", noMenu);

  // the corner handle sets the widget's width and height traits
  handle.addEventListener("pointerdown", (e) => {
    e.stopPropagation();
    e.preventDefault();
    handle.setPointerCapture(e.pointerId);
    const start = { x: e.clientX, y: e.clientY, w: view.clientWidth, h: view.clientHeight };
    const size = (ev) => [Math.max(64, Math.round(start.w + ev.clientX - start.x)),
                          Math.max(64, Math.round(start.h + ev.clientY - start.y))];
    const move = (ev) => {
      const [w, h] = size(ev);
      view.style.width = `${w}px`;
      view.style.height = `${h}px`;
    };
    const up = (ev) => {
      handle.removeEventListener("pointermove", move);
      handle.removeEventListener("pointerup", up);
      handle.removeEventListener("pointercancel", up);
      const [w, h] = size(ev);
      model.set("width", w);
      model.set("height", h);
      model.save_changes();
    };
    handle.addEventListener("pointermove", move);
    handle.addEventListener("pointerup", up);
    handle.addEventListener("pointercancel", up);
  });

  model.on("change:frame_seq", showFrame);
  model.on("change:error", showError);
  model.on("change:width", applySize);
  model.on("change:height", applySize);
  applySize();
  showFrame();
  showError();

  return {
    element: view,
    showMessage(text) {
      message.textContent = text;
      message.hidden = !text;
    },
    destroy() {
      observer.disconnect();
      clearTimeout(resizeTimer);
      ratioQuery?.removeEventListener("change", onRatio);
      if (raf) cancelAnimationFrame(raf);
      model.off("change:frame_seq", showFrame);
      model.off("change:error", showError);
      model.off("change:width", applySize);
      model.off("change:height", applySize);
      if (url) URL.revokeObjectURL(url);
    },
  };
}
