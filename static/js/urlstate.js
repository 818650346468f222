// The page's address holds the open job, frame and track (`#job=…&frame=…&track=…`), so a
// view can be shared and reopened exactly. While playing it is rewritten at most every
// WRITE_MS (browsers throttle history updates).

const WRITE_MS = 400;
let pending = null;
let timer = null;
let lastWritten = "";

/** {job, frame, track} from a hash like "#job=abc&frame=12&track=2" (missing parts null). */
export function parseHash(hash) {
  const params = new URLSearchParams(String(hash || "").replace(/^#/, ""));
  const int = (name) => {
    const value = params.get(name);
    return value !== null && /^\d+$/.test(value) ? Number(value) : null;
  };
  const job = params.get("job");
  return { job: job && /^[\w-]+$/.test(job) ? job : null, frame: int("frame"), track: int("track") };
}

export function formatHash({ job, frame, track }) {
  const params = new URLSearchParams();
  if (job) params.set("job", job);
  if (job && Number.isInteger(frame)) params.set("frame", String(frame));
  if (job && Number.isInteger(track)) params.set("track", String(track));
  const text = params.toString();
  return text ? `#${text}` : "";
}

/** Write the view into the address (replacing the history entry); `now` skips the delay. */
export function writeHash(state, { now = false } = {}) {
  pending = formatHash(state);
  if (now) { flush(); return; }
  if (timer === null) timer = setTimeout(flush, WRITE_MS);
}

function flush() {
  if (timer !== null) { clearTimeout(timer); timer = null; }
  if (pending === null || pending === lastWritten) return;
  lastWritten = pending;
  const url = `${window.location.pathname}${window.location.search}${pending}`;
  history.replaceState(null, "", url);
  pending = null;
}

/** The hash the page wrote last (so that a hashchange it caused itself can be ignored). */
export const writtenHash = () => lastWritten;
