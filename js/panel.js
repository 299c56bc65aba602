// The side panel: the structures as a collapsible tree of groups, each row with visibility, colour, opacity,
// occlusion (how much it hides what lies behind it), a Γ slider labelled with the Sline stages and, behind its ⋯ button, the style of its lines and hatching
// (line colour and width, stippling, halo); a group's row sets all its members. Above them, a button per view: the six
// anatomical ones and the scene's bookmarks, each sending a `view` message (the kernel moves the camera there
// in a short transition).
// Edits go to the kernel as `style` messages; what the kernel accepted comes back in the `structures` trait
// and is shown here. The row of the `selected` structure (a click in the view, or on its name here) is
// highlighted and scrolled into sight; the Quiz button sets `quiz`, which hides the names until one is revealed.

function make(tag, className, props = {}) {
  const node = document.createElement(tag);
  if (className) node.className = className;
  return Object.assign(node, props);
}

// groups (with every ancestor) and structures, flattened depth first in the order first seen
function flatten(structures) {
  const root = { children: [] };
  const nodes = new Map([["", root]]);
  for (const s of structures) {
    let parent = root;
    let path = "";
    const ancestors = [];
    for (const part of s.group ? s.group.split("/") : []) {
      path = path ? `${path}/${part}` : part;
      if (!nodes.has(path)) {
        const node = { group: path, label: part, children: [], members: [], ancestors: [...ancestors] };
        nodes.set(path, node);
        parent.children.push(node);
      }
      parent = nodes.get(path);
      parent.members.push(s.name);
      ancestors.push(path);
    }
    parent.children.push({ structure: s.name, label: s.name, ancestors: [...ancestors] });
  }
  const rows = [];
  (function walk(node) {
    for (const child of node.children) {
      rows.push(child);
      if (child.group !== undefined) walk(child);
    }
  })(root);
  return rows;
}

export function createPanel({ model, sender, showMessage }) {
  const names = model.get("stage_names");
  const stageOf = (g) => names[Math.min(Math.floor(g), names.length - 1)];
  const panel = make("div", "sline-panel");
  const tools = make("div", "sline-tools");
  const filter = make("input", "sline-filter", { type: "search", placeholder: "Filter structures", spellcheck: false });
  const exportButton = make("button", "sline-export", {
    type: "button",
    textContent: "Export PNG",
    title: "download a PNG rendered by the kernel at full resolution",
  });
  const quizButton = make("button", "sline-quiz-button", {
    type: "button",
    textContent: "Quiz",
    title: "quiz: hide the labels and names; a click on a structure reveals its name",
  });
  quizButton.setAttribute("aria-pressed", "false");
  tools.append(filter, quizButton, exportButton);
  const views = make("div", "sline-views", { role: "toolbar", ariaLabel: "views" });
  function buildViews() {
    const anatomical = model.get("anatomical_views").map((name) =>
      make("button", "sline-view-button sline-anatomical", {
        type: "button",
        textContent: name[0].toUpperCase(),
        title: `${name} view (in the scene's patient frame)`,
        value: name,
      }),
    );
    const bookmarks = model.get("view_names").map((name) =>
      make("button", "sline-view-button sline-bookmark", {
        type: "button",
        textContent: name,
        title: `the view ${name} (scene.views)`,
        value: name,
      }),
    );
    views.replaceChildren(...anatomical, ...bookmarks);
  }
  views.addEventListener("click", (e) => {
    const button = e.target.closest("button");
    if (button) sender.send("view", { name: button.value });
  });
  const scale = make("div", "sline-scale");
  const marks = make("div", "sline-scale-marks");
  for (const [i, n] of names.entries())
    marks.append(make("span", "", { textContent: n, style: `left:${(100 * i) / 5}%` }));
  scale.append(marks, make("span", "sline-scale-end", { textContent: "Γ" }));
  const ticks = make("datalist", "", { id: `sline-ticks-${sender.view}` });
  for (let i = 0; i <= 5; i++) ticks.append(make("option", "", { value: String(i) }));
  // the captions of the two number boxes at the end of each row
  const columns = make("div", "sline-columns");
  columns.append(
    make("span", "", { textContent: "opacity", title: "opacity of the fill and lines" }),
    make("span", "", {
      textContent: "hides",
      title: "occlusion: how much it hides what lies behind it (1: hidden lines)",
    }),
  );
  const tree = make("div", "sline-tree");
  panel.append(tools, views, scale, ticks, columns, tree);

  let rows = []; // {item, el, controls}
  let signature = "";
  const collapsed = new Set();
  const busy = new Map(); // control → time of the user's last edit: not overwritten while in use

  function style(name) {
    return model.get("structures").find((s) => s.name === name);
  }
  function membersOf(item) {
    const all = model.get("structures");
    return item.group !== undefined ? all.filter((s) => item.members.includes(s.name)) : [style(item.structure)];
  }

  // one message per animation frame while a control moves; the final value on `change`
  const queued = new Map(); // "name field" → newest value not yet sent
  const scheduled = new Set();
  function edit(name, field, value, interacting) {
    const key = `${name}\u0000${field}`;
    if (!interacting) {
      queued.delete(key); // a pending interactive send is superseded by the final value
      sender.send("style", { name, field, value, interacting: false });
      return;
    }
    queued.set(key, value);
    if (scheduled.has(key)) return;
    scheduled.add(key);
    requestAnimationFrame(() => {
      scheduled.delete(key);
      if (!queued.has(key)) return;
      const v = queued.get(key);
      queued.delete(key);
      sender.send("style", { name, field, value: v, interacting: true });
    });
  }
  function touch(control) {
    busy.set(control, performance.now());
  }

  function buildRow(item) {
    const isGroup = item.group !== undefined;
    const name = isGroup ? item.group : item.structure;
    const el = make("div", isGroup ? "sline-row sline-group-row" : "sline-row");
    if (isGroup) el.dataset.group = name;
    else el.dataset.structure = name;
    el.style.setProperty("--depth", String(item.ancestors.length));
    const head = make("div", "sline-row-head");
    const twisty = make("button", "sline-twisty", { type: "button", hidden: !isGroup, title: "collapse / expand" });
    const visible = make("input", "sline-visible", { type: "checkbox", title: "visible" });
    const label = make("span", "sline-name", { textContent: item.label, title: name });
    if (!isGroup) label.addEventListener("click", () => select(name));
    head.append(twisty, visible);
    let color = null,
      opacity = null;
    if (!isGroup) {
      color = make("input", "sline-color", { type: "color", title: "colour" });
      head.append(color);
    }
    head.append(label);
    if (!isGroup) {
      opacity = make("input", "sline-opacity", { type: "number", min: "0", max: "1", step: "0.1", title: "opacity" });
      head.append(opacity);
    }
    // beside opacity, for a structure or a whole group: 1 draws the parts as a hidden-line illustration
    const occlusion = make("input", "sline-occlusion", {
      type: "number",
      min: "0",
      max: "1",
      step: "0.25",
      title: "occlusion: how much it hides the lines and fills behind it (0 see-through, 1 hidden lines)",
    });
    head.append(occlusion);
    const line = make("div", "sline-row-gamma");
    const gamma = make("input", "sline-gamma", { type: "range", min: "0", max: "5", step: "0.05" });
    gamma.setAttribute("list", ticks.id);
    gamma.setAttribute("aria-label", `Γ of ${name}`);
    const stage = make("span", "sline-stage");
    const more = make("button", "sline-more", {
      type: "button",
      textContent: "⋯",
      title: "line colour and width, stippling and halo",
    });
    more.setAttribute("aria-expanded", "false");
    line.append(gamma, stage, more);
    // the style of lines and hatching, folded away: set once per figure, not while exploring
    const drawer = make("div", "sline-style", { hidden: true });
    const lineColorLabel = make("label", "sline-line-color", { title: "colour of the lines and hatching strokes" });
    const lineColor = make("input", "", { type: "color" });
    lineColorLabel.append(lineColor, document.createTextNode("lines"));
    const lineWidthLabel = make("label", "sline-line-width", {
      title: "the lines' width, times the frame's own (0.003 of its height, for every structure alike)",
    });
    const lineWidth = make("input", "", { type: "number", min: "0.25", max: "10", step: "0.25" });
    lineWidthLabel.append(document.createTextNode("width ×"), lineWidth);
    const stippleLabel = make("label", "sline-stipple", {
      title: "stippled hatching: dots instead of strokes (paper Fig. 10)",
    });
    const stipple = make("input", "", { type: "checkbox" });
    stippleLabel.append(stipple, document.createTextNode("⁘ stipple"));
    const haloLabel = make("label", "sline-halo", {
      title: "the stroke value around each seed (0.6 in the paper); lower gives darker, fuller hatching",
    });
    const halo = make("input", "", { type: "number", min: "0", max: "1", step: "0.1" });
    haloLabel.append(document.createTextNode("halo"), halo);
    drawer.append(lineColorLabel, lineWidthLabel, stippleLabel, haloLabel);
    el.append(head, line, drawer);
    more.addEventListener("click", () => {
      drawer.hidden = !drawer.hidden;
      more.setAttribute("aria-expanded", String(!drawer.hidden));
    });

    twisty.addEventListener("click", () => {
      if (collapsed.has(name)) collapsed.delete(name);
      else collapsed.add(name);
      layout();
    });
    visible.addEventListener("change", () => {
      touch(visible);
      edit(name, "visible", visible.checked, false);
    });
    const onGamma = (interacting) => () => {
      touch(gamma);
      const g = Number(gamma.value);
      stage.textContent = stageOf(g);
      edit(name, "gamma", g, interacting);
    };
    gamma.addEventListener("input", onGamma(true));
    gamma.addEventListener("change", onGamma(false));
    stipple.addEventListener("change", () => {
      touch(stipple);
      edit(name, "hatching", stipple.checked ? "stipple" : "lines", false);
    });
    if (color) {
      color.addEventListener("input", () => (touch(color), edit(name, "color", color.value, true)));
      color.addEventListener("change", () => (touch(color), edit(name, "color", color.value, false)));
    }
    lineColor.addEventListener("input", () => (touch(lineColor), edit(name, "line_color", lineColor.value, true)));
    lineColor.addEventListener("change", () => (touch(lineColor), edit(name, "line_color", lineColor.value, false)));
    // numbers are sent as typed: the kernel checks the range and says so when it is wrong
    for (const [input, field] of [
      [opacity, "opacity"],
      [halo, "halo"],
      [lineWidth, "line_width"],
      [occlusion, "occlusion"],
    ]) {
      if (!input) continue;
      input.addEventListener("change", () => {
        touch(input);
        edit(name, field, input.value === "" ? null : Number(input.value), false);
      });
      input.addEventListener("keydown", (e) => e.key === "Enter" && input.blur());
    }
    return {
      item,
      el,
      name,
      controls: {
        visible,
        gamma,
        stage,
        stipple,
        halo,
        lineColor,
        lineWidth,
        color,
        opacity,
        occlusion,
        twisty,
        label,
      },
    };
  }

  // a control the user is moving is not overwritten by the kernel's echo of an earlier value; once it has
  // been still for a moment the panel shows what the kernel has again
  const HOLD_MS = 600;
  let resync = 0;
  function settable(control, force) {
    if (force || !control) return !!control;
    if (document.activeElement === control && control.type === "number") return false;
    const t = busy.get(control);
    const left = t ? t + HOLD_MS - performance.now() : 0;
    if (left <= 0) return true;
    clearTimeout(resync);
    resync = setTimeout(() => update(), left + 20);
    return false;
  }

  function update(force = false) {
    for (const row of rows) {
      const members = membersOf(row.item).filter(Boolean);
      if (!members.length) continue;
      const c = row.controls;
      const gammas = members.map((s) => s.gamma);
      const mixed = gammas.some((g) => g !== gammas[0]);
      const g = gammas.reduce((a, b) => a + b, 0) / gammas.length;
      if (settable(c.gamma, force)) {
        c.gamma.value = String(g);
        c.stage.textContent = mixed ? "mixed" : stageOf(g);
      }
      c.gamma.title = `Γ ${mixed ? "≈ " : ""}${g.toFixed(2)} · ${stageOf(g)}`;
      const shown = members.filter((s) => s.visible).length;
      if (settable(c.visible, force)) {
        c.visible.checked = shown === members.length;
        c.visible.indeterminate = shown > 0 && shown < members.length;
      }
      row.el.classList.toggle("sline-hidden-structure", shown === 0);
      const stippled = members.filter((s) => s.hatching === "stipple").length;
      if (settable(c.stipple, force)) {
        c.stipple.checked = stippled === members.length;
        c.stipple.indeterminate = stippled > 0 && stippled < members.length;
      }
      const halos = members.map((s) => s.halo);
      if (settable(c.halo, force)) c.halo.value = halos.every((h) => h === halos[0]) ? String(halos[0]) : "";
      const widths = members.map((s) => s.line_width);
      if (settable(c.lineWidth, force))
        c.lineWidth.value = widths.every((w) => w === widths[0]) ? String(widths[0]) : "";
      if (settable(c.lineColor, force)) c.lineColor.value = members[0].line_color;
      if (c.color && settable(c.color, force)) c.color.value = members[0].color;
      if (c.opacity && settable(c.opacity, force)) c.opacity.value = String(members[0].opacity);
      const occlusions = members.map((s) => s.occlusion);
      if (settable(c.occlusion, force))
        c.occlusion.value = occlusions.every((o) => o === occlusions[0]) ? String(occlusions[0]) : "";
      if (row.item.group !== undefined) c.twisty.textContent = collapsed.has(row.name) ? "▸" : "▾";
    }
  }

  function layout() {
    const text = filter.value.trim().toLowerCase();
    const matches = (name) => name.toLowerCase().includes(text);
    for (const row of rows) {
      const { item } = row;
      let show;
      if (text) {
        const inMatchingGroup = item.ancestors.some(matches);
        show = matches(row.name) || inMatchingGroup || (item.group !== undefined && item.members.some(matches));
      } else {
        show = !item.ancestors.some((a) => collapsed.has(a));
      }
      row.el.hidden = !show;
      if (item.group !== undefined) row.controls.twisty.textContent = collapsed.has(row.name) ? "▸" : "▾";
    }
  }

  function rebuild() {
    const structures = model.get("structures");
    const sig = JSON.stringify(structures.map((s) => [s.name, s.group]));
    if (sig !== signature) {
      signature = sig;
      rows = flatten(structures).map(buildRow);
      queueMicrotask(showSelected);
      tree.replaceChildren(...rows.map((r) => r.el));
      layout();
      showQuiz();
    }
    update();
  }

  // -- selection and the quiz -------------------------------------------------------------------------------
  function select(name) {
    model.set("selected", name);
    model.save_changes();
  }
  function showSelected() {
    const name = model.get("selected");
    let chosen = null;
    for (const row of rows) {
      const on = row.item.structure !== undefined && row.name === name;
      row.el.classList.toggle("sline-selected", on);
      if (on) chosen = row;
    }
    showQuiz();
    if (!chosen) return;
    if (chosen.item.ancestors.some((a) => collapsed.has(a))) {
      for (const a of chosen.item.ancestors) collapsed.delete(a);
      layout();
    }
    if (chosen.el.hidden) return; // filtered out
    // into sight within the tree alone (scrollIntoView would scroll the notebook too)
    const top = chosen.el.offsetTop - tree.offsetTop;
    if (top < tree.scrollTop) tree.scrollTop = top;
    else if (top + chosen.el.offsetHeight > tree.scrollTop + tree.clientHeight)
      tree.scrollTop = top + chosen.el.offsetHeight - tree.clientHeight;
  }
  // in quiz mode every name is hidden but that of the structure a click revealed
  function showQuiz() {
    const quiz = model.get("quiz"),
      revealed = model.get("selected");
    panel.classList.toggle("sline-quiz", quiz);
    quizButton.setAttribute("aria-pressed", String(quiz));
    filter.disabled = quiz;
    if (quiz && filter.value) {
      filter.value = "";
      layout();
    }
    for (const row of rows) {
      const hidden = quiz && row.name !== revealed;
      row.controls.label.textContent = hidden ? "?" : row.item.label;
      row.controls.label.title = hidden ? "" : row.name;
    }
  }
  quizButton.addEventListener("click", () => {
    model.set("quiz", !model.get("quiz"));
    model.save_changes();
  });

  filter.addEventListener("input", layout);
  exportButton.addEventListener("click", () => {
    exportButton.disabled = true;
    exportButton.textContent = "Exporting…";
    sender.send("export", {}, (msg, buffers) => {
      exportButton.disabled = false;
      exportButton.textContent = "Export PNG";
      if (msg.type !== "export" || !buffers.length) return; // the error is shown over the view
      const url = URL.createObjectURL(new Blob([buffers[0]], { type: "image/png" }));
      const a = make("a", "", { href: url, download: msg.filename || "sline-widget.png" });
      document.body.append(a);
      a.click();
      a.remove();
      setTimeout(() => URL.revokeObjectURL(url), 10000);
    });
  });
  // a rejected edit: put the controls back to what the kernel has
  sender.onError((msg) => {
    if (msg.request === "style") update(true);
    showMessage(msg.message);
  });
  const showPanel = () => (panel.hidden = !model.get("panel"));

  model.on("change:structures", rebuild);
  model.on("change:panel", showPanel);
  model.on("change:view_names", buildViews);
  model.on("change:selected", showSelected);
  model.on("change:quiz", showQuiz);
  buildViews();
  rebuild();
  showPanel();
  showSelected();
  return {
    element: panel,
    destroy() {
      model.off("change:structures", rebuild);
      model.off("change:panel", showPanel);
      model.off("change:view_names", buildViews);
      model.off("change:selected", showSelected);
      model.off("change:quiz", showQuiz);
    },
  };
}
