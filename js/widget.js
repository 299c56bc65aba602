// The front end: shows the frames the kernel renders. Orbit, sliders and streaming come with the widget issue.

function render({ model, el }) {
  el.classList.add("sline-widget");
  const img = document.createElement("img");
  img.className = "sline-frame";
  img.alt = "sline-widget view";
  img.draggable = false;
  const message = document.createElement("div");
  message.className = "sline-message";
  el.append(img, message);

  let shown = null;
  function showFrame() {
    const bytes = model.get("frame");
    if (!bytes || bytes.byteLength === 0) return;
    const url = URL.createObjectURL(new Blob([bytes], { type: `image/${model.get("frame_format")}` }));
    img.onload = () => {
      if (shown) URL.revokeObjectURL(shown);
      shown = url;
    };
    img.src = url;
  }
  function showError() {
    const text = model.get("error");
    message.textContent = text;
    message.hidden = !text;
  }

  model.on("change:frame_seq", showFrame);
  model.on("change:error", showError);
  showFrame();
  showError();
  return () => {
    model.off("change:frame_seq", showFrame);
    model.off("change:error", showError);
    if (shown) URL.revokeObjectURL(shown);
  };
}

export default { render };
