// Offline views: a ring of views the kernel rendered beforehand (`SlineWidget.keep_offline`, `save_html`) — a
// turn of azimuths at a few elevations — that a drag turns through, showing the nearest, where no kernel answers.

// degrees per pixel dragged, the live view's too: a drag turns as far with a kernel as without
export const ORBIT_DEG_PER_PX = 0.4;
const HINT = "offline view · drag to turn";
const HINT_TITLE = "No kernel answers: a drag turns through views rendered beforehand (keep_offline)";

const wrap = (deg) => ((((deg + 180) % 360) + 360) % 360) - 180; // into [-180, 180)

// The index in `ring.frames` (row by row of elevation, each row a turn of azimuths) of the view nearest to
// `azimuth`, `elevation`.
export function nearestView(ring, azimuth, elevation) {
  let a = 0,
    e = 0;
  ring.azimuths.forEach((az, i) => {
    if (Math.abs(wrap(azimuth - az)) < Math.abs(wrap(azimuth - ring.azimuths[a]))) a = i;
  });
  ring.elevations.forEach((el, i) => {
    if (Math.abs(elevation - el) < Math.abs(elevation - ring.elevations[e])) e = i;
  });
  return e * ring.azimuths.length + a;
}

// Turns through `ring` under drags (the main button, no shift) on `target` while `active()`: right turns the
// azimuth down and down the elevation up, as the live view orbits, from `start()` ({azimuth, elevation}) on the
// first drag (or the first move of one once `active()`: a drag may be what finds the kernel gone).
// `show(index, angles)` shows a view.
export function createScrubber({ target, ring, start, active, show, ignore = () => false }) {
  const low = Math.min(...ring.elevations),
    high = Math.max(...ring.elevations);
  let angles = null;
  let pointer = null;
  function down(e) {
    if (ignore(e) || e.button !== 0 || e.shiftKey) return;
    pointer = { id: e.pointerId, x: e.clientX, y: e.clientY };
    if (!active()) return;
    target.setPointerCapture?.(e.pointerId);
    e.preventDefault();
  }
  function move(e) {
    if (!pointer || e.pointerId !== pointer.id) return;
    const dx = e.clientX - pointer.x,
      dy = e.clientY - pointer.y;
    pointer.x = e.clientX;
    pointer.y = e.clientY;
    if (!active() || (!dx && !dy)) return;
    if (!angles) {
      const { azimuth = 0, elevation = 0 } = start() || {};
      angles = { azimuth, elevation: Math.min(Math.max(elevation, low), high) };
    }
    angles.azimuth = (((angles.azimuth - dx * ORBIT_DEG_PER_PX) % 360) + 360) % 360;
    angles.elevation = Math.min(Math.max(angles.elevation + dy * ORBIT_DEG_PER_PX, low), high);
    show(nearestView(ring, angles.azimuth, angles.elevation), { ...angles });
  }
  function up(e) {
    if (pointer && e.pointerId === pointer.id) pointer = null;
  }
  target.addEventListener("pointerdown", down);
  target.addEventListener("pointermove", move);
  target.addEventListener("pointerup", up);
  target.addEventListener("pointercancel", up);
  return {
    // the next drag starts from `start()` again (the kernel's camera, once it answers)
    reset() {
      angles = null;
      pointer = null;
    },
    destroy() {
      target.removeEventListener("pointerdown", down);
      target.removeEventListener("pointermove", move);
      target.removeEventListener("pointerup", up);
      target.removeEventListener("pointercancel", up);
    },
  };
}

function hintElement(className) {
  const hint = document.createElement("div");
  hint.className = className;
  hint.textContent = HINT;
  hint.title = HINT_TITLE;
  return hint;
}

// The widget's offline layer over its view: the ring of the `offline` trait, shown while the kernel does not
// answer (see protocol.js); with a live kernel it stays hidden and changes nothing.
export function createOfflineLayer({ model, sender, view }) {
  const img = Object.assign(document.createElement("img"), {
    className: "sline-offline",
    alt: "sline-widget offline view",
    draggable: false,
    hidden: true,
  });
  const hint = hintElement("sline-offline-hint");
  hint.hidden = true;
  // over the frames, under the message and the corner handle
  const frames = view.querySelector(".sline-stream") || view.firstChild;
  frames ? frames.after(img) : view.append(img);
  view.append(hint);
  let ring = null;
  let urls = [];
  let scrubber = null;
  const offline = () => ring !== null && !sender.answering();

  function load() {
    for (const url of urls) URL.revokeObjectURL(url);
    scrubber?.destroy();
    const value = model.get("offline");
    ring = value?.frames?.length ? value : null;
    urls = ring ? ring.frames.map((f) => URL.createObjectURL(new Blob([f], { type: `image/${ring.format}` }))) : [];
    scrubber = ring
      ? createScrubber({
          target: view,
          ring,
          start: () => model.get("camera"),
          active: offline,
          // the frames let pointer events through to the view; the corner handle and the message are not the scene
          ignore: (e) => e.target !== view,
          show(index) {
            img.src = urls[index];
            img.hidden = false;
            view.dataset.offlineView = String(index); // a hook for tests
          },
        })
      : null;
    update();
  }
  function update() {
    const on = offline();
    hint.hidden = !on;
    view.classList.toggle("sline-offline-mode", on);
    if (!on) {
      img.hidden = true;
      delete view.dataset.offlineView;
    }
  }
  function answering(yes) {
    if (yes) scrubber?.reset();
    update();
  }
  const frameArrived = () => sender.heard();
  // the widget manager marks the model's comm dead (the kernel shut down, restarting or gone): ask the kernel,
  // with a message it takes as it is, whether it is still there
  function probe() {
    const width = view.clientWidth,
      height = view.clientHeight;
    if (width && height) sender.send("resize", { width, height, pixel_ratio: window.devicePixelRatio || 1 });
  }
  sender.onAnswering(answering);
  model.on("change:offline", load);
  model.on("change:frame_seq", frameArrived);
  model.on("comm_live_update", probe);
  load();
  return {
    destroy() {
      scrubber?.destroy();
      for (const url of urls) URL.revokeObjectURL(url);
      model.off("change:offline", load);
      model.off("change:frame_seq", frameArrived);
      model.off("comm_live_update", probe);
    },
  };
}

// The viewer of a page without a kernel (`save_html`, and the HTML output that nbconvert shows): `root` holds
// the first view's <img> and the ring as JSON, its frames base64.
export function attachPage(root) {
  if (!root || root.dataset.slineAttached) return;
  const data = root.querySelector("script.sline-ring");
  const img = root.querySelector("img");
  if (!data || !img) return;
  root.dataset.slineAttached = "1";
  const ring = JSON.parse(data.textContent);
  const urls = ring.frames.map((f) => `data:image/${ring.format};base64,${f}`);
  const hint = hintElement("sline-offline-hint");
  Object.assign(hint.style, {
    position: "absolute",
    left: "6px",
    top: "6px",
    padding: "1px 6px",
    borderRadius: "3px",
    background: "rgba(255, 255, 255, 0.85)",
    color: "#555",
    font: "11px system-ui, sans-serif",
    pointerEvents: "none",
  });
  root.append(hint);
  root.dataset.view = String(nearestView(ring, ring.camera.azimuth, ring.camera.elevation));
  createScrubber({
    target: root,
    ring,
    start: () => ring.camera,
    active: () => true,
    show(index) {
      img.src = urls[index];
      root.dataset.view = String(index);
    },
  });
}
