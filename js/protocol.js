// The custom messages between the front end and the kernel: each carries one of these as its `type`
// (the same list is MESSAGES in src/sline_widget/widget.py; tests/test_widget.py checks they agree).
// front end → kernel: orbit, zoom, pan, fit, camera, view, style, resize, ack, export, pick, hover, and batch
// (several of these as `parts`); kernel → front end: export, pick, hover, error.
export const MESSAGES = [
  "orbit",
  "zoom",
  "pan",
  "fit",
  "camera",
  "view",
  "style",
  "resize",
  "ack",
  "export",
  "pick",
  "hover",
  "batch",
  "error",
];

// A live kernel answers every message with its status, busy then idle, whether it draws a frame for it or not.
// None within NO_ANSWER_MS, or a comm that refuses to send (JupyterLab's once the kernel is shut down), means no
// kernel is there: a page's widget manager without one (nbconvert's, or a notebook opened with its saved widget
// state) has no comm and drops what is sent.
export const NO_ANSWER_MS = 2000;

// One sender per view: ids for replies and latency, the view's name so replies find their way back, and
// whether the kernel answers.
export function makeSender(model) {
  const view = Math.random().toString(36).slice(2, 10);
  const replies = new Map();
  const errorListeners = [];
  const answerListeners = [];
  const unanswered = new Map(); // id → when it was sent
  let answering = true;
  let answerTimer = 0;
  let next = 1;
  function setAnswering(yes) {
    if (yes === answering) return;
    answering = yes;
    for (const f of answerListeners) f(yes);
  }
  // the kernel takes messages in order: an answer to one answers those before it
  function heard(id = Infinity) {
    for (const sent of unanswered.keys()) if (sent <= id) unanswered.delete(sent);
    setAnswering(true);
  }
  function checkAnswers() {
    answerTimer = 0;
    if (!unanswered.size) return;
    const oldest = Math.min(...unanswered.values()),
      now = performance.now();
    if (now - oldest < NO_ANSWER_MS) {
      answerTimer = setTimeout(checkAnswers, oldest + NO_ANSWER_MS - now);
      return;
    }
    unanswered.clear();
    setAnswering(false);
  }
  function send(type, content = {}, onReply) {
    if (!MESSAGES.includes(type)) throw new Error(`sline-widget: no message type ${type}`);
    const id = next++;
    if (onReply) replies.set(id, onReply);
    unanswered.set(id, performance.now());
    if (!answerTimer) answerTimer = setTimeout(checkAnswers, NO_ANSWER_MS);
    try {
      model.send({ type, id, view, ...content }, { iopub: { status: () => heard(id) } });
    } catch {
      replies.delete(id);
      unanswered.clear();
      setAnswering(false);
    }
    return id;
  }
  function receive(msg, buffers) {
    heard();
    if (!msg || msg.view !== view) return;
    if (msg.type === "error") for (const f of errorListeners) f(msg);
    const done = replies.get(msg.id);
    if (done) {
      replies.delete(msg.id);
      done(msg, buffers || []);
    }
  }
  model.on("msg:custom", receive);
  return {
    view,
    send,
    onError: (f) => errorListeners.push(f),
    // f(answering) when the kernel stops or starts answering; `heard` for other signs of it (a frame)
    onAnswering: (f) => answerListeners.push(f),
    answering: () => answering,
    heard: () => heard(),
    close: () => {
      model.off("msg:custom", receive);
      clearTimeout(answerTimer);
    },
  };
}
