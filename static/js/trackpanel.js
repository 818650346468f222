// Facts about a results document for the selected track's panel (views/tracks.js): its
// statistics, and the parameters in force at a frame.

/**
 * Statistics of track `id` in a results document. first/last: its first and last frame in
 * the document (tracked or lost); lost: frames between them where it is lost or absent;
 * fitness over its tracked frames except its first (there the window is scored against
 * the model taken from it). null when the track is not in the document.
 */
export function trackStats(doc, id) {
  let first = null;
  let last = null;
  let tracked = 0;
  const fitness = [];
  for (const frame of doc.frames) {
    const t = frame.tracks.find((x) => x.id === id);
    if (!t) continue;
    if (first === null) first = frame.frame;
    else if (t.state === "tracked" && Number.isFinite(t.fitness)) fitness.push(t.fitness);
    last = frame.frame;
    if (t.state === "tracked") tracked += 1;
  }
  if (first === null) return null;
  const mean = fitness.length ? fitness.reduce((a, b) => a + b, 0) / fitness.length : NaN;
  const min = fitness.length ? Math.min(...fitness) : NaN;
  return { id, first, last, tracked, lost: last - first + 1 - tracked, mean, min };
}

/** The parameters in force at `frame`: the first set with every later change up to it. */
export function paramsAt(doc, frame) {
  const params = { ...(doc.params || {}) };
  for (const change of doc.param_changes || []) {
    if (change.frame <= frame) Object.assign(params, change.params);
  }
  return params;
}
