// Playing a job's frames at the clip's frame rate. The JPEG frames the API serves by index
// are prefetched into a small ring of decoded images ahead of the play head (a few behind
// it, for stepping back), at most PARALLEL requests at a time, nearest first. Playback
// never skips a frame: when the next one is not decoded yet the player waits for it (a
// stall, counted in `stats()`), then carries on at the clip's rate from there.

import { authHeaders, hasToken } from "./api.js";

export const AHEAD = 30;     // frames kept decoded ahead of the play head
export const BEHIND = 10;    // and behind it
export const PARALLEL = 6;   // requests in flight (a browser's per-host limit)
export const START_BUFFER = 8;     // frames decoded ahead before the clock starts
export const START_WAIT_MS = 1500; // the longest it waits for them
export const RETRY_MS = 1000;      // a frame that failed to load is asked for again after this
export const GIVE_UP_MS = 8000;    // playing waits this long for one frame, then pauses

/** Decoded frames of one video around a play head. */
export class FrameRing {
  constructor() {
    this.videoId = null;
    this.count = 0;
    this.slots = new Map();    // index -> {image, promise, ready, failed}
    this.inflight = 0;
    this.head = 0;
    this.waiters = new Map();  // index -> [resolve]
    this.has = null;           // index -> whether the server has its picture (null: every one)
  }

  setVideo(videoId, count) {
    if (videoId !== this.videoId) {
      this.slots.clear();
      this.waiters.clear();
      this.videoId = videoId;
    }
    this.count = count;
  }

  url(index) {
    return `/api/videos/${encodeURIComponent(this.videoId)}/frames/${index}`;
  }

  /** The first frame from `index` on, going `direction` (+1 or -1), whose picture the server
   * has: a live stream's frames dropped while tracking was busy or paused have none, and
   * playing or stepping waits on them for ever. `index` itself when there is none. */
  nearestPicture(index, direction = 1) {
    if (!this.has) return index;
    for (let k = index; k >= 0 && k < this.count; k += direction) if (this.has(k)) return k;
    return index;
  }

  /** The decoded image of frame `index`, or null while it is not ready. */
  ready(index) {
    const slot = this.slots.get(index);
    return slot && slot.ready ? slot.image : null;
  }

  /** A promise of frame `index` (decoded), loading it first if needed. */
  load(index) {
    const slot = this.slots.get(index);
    if (slot && !slot.failed) return slot.promise;
    return this._start(index);
  }

  /** Move the play head: keep [index - BEHIND, index + AHEAD] and fill it, nearest first. */
  moveTo(index) {
    this.head = index;
    for (const key of Array.from(this.slots.keys())) {
      if (key < index - BEHIND || key > index + AHEAD) {
        const slot = this.slots.get(key);
        if (slot.ready || slot.failed) this.slots.delete(key);
      }
    }
    this._pump();
  }

  _pump() {
    // The AHEAD frames with pictures after the head and BEHIND before it, nearest first (a
    // live stream's dropped frames are passed over, not counted).
    const wanted = [this.head];
    for (let k = 0, at = this.head; k < AHEAD; k += 1) wanted.push(at = this.nearestPicture(at + 1));
    for (let k = 1, at = this.head; k <= BEHIND; k += 1) {
      wanted.splice(Math.min(wanted.length, 2 * k), 0, at = this.nearestPicture(at - 1, -1));
    }
    for (const index of wanted) {
      if (this.inflight >= PARALLEL) return;
      if (index < 0 || index >= this.count) continue;
      if (this.has && !this.has(index)) continue;  // a live stream's dropped or old frames
      const slot = this.slots.get(index);
      if (slot && !(slot.failed && performance.now() - slot.failedAt > RETRY_MS)) continue;
      this._start(index);
    }
  }

  _start(index) {
    const slot = { image: null, ready: false, failed: false, promise: null };
    this.inflight += 1;
    const videoId = this.videoId;
    slot.promise = decode(this.url(index)).then((image) => {
      slot.image = image;
      slot.ready = true;
      return image;
    }, (error) => {
      slot.failed = true;
      slot.failedAt = performance.now();
      throw error;
    }).finally(() => {
      this.inflight -= 1;
      if (videoId === this.videoId) this._pump();
    });
    slot.promise.catch(() => {});
    this.slots.set(index, slot);
    return slot.promise;
  }
}

/** One frame as a decoded image: an Image with decode() (cached by the browser), or with an
 * access token (which an <img> cannot send) fetched and made an ImageBitmap. */
async function decode(url) {
  if (hasToken()) {
    const response = await fetch(url, { headers: authHeaders() });
    if (!response.ok) throw new Error(`frame request answered ${response.status}`);
    return createImageBitmap(await response.blob());
  }
  const image = new Image();
  image.decoding = "async";
  image.src = url;
  await image.decode();
  return image;
}

/**
 * The play clock. opts: {ring, draw(index, image), ended(), state(playing), gaveUp(index)}
 * (frame `index` did not arrive within GIVE_UP_MS); set `fps` and `count` as they
 * become known. `seek` shows a frame as soon as it is decoded; `play` runs from the current one.
 */
export class Player {
  constructor({ ring, draw, ended = () => {}, state = () => {}, gaveUp = () => {} }) {
    this.gaveUp = gaveUp;
    this.ring = ring;
    this.drawFn = draw;
    this.ended = ended;
    this.stateFn = state;
    this.fps = 25;
    this.count = 1;
    this.frame = 0;           // the frame on screen (or being fetched for it)
    this.playing = false;
    this.raf = 0;
    this.due = 0;
    this.waitingSince = 0;
    this.buffering = false;
    this.seekToken = 0;
    this.plays = 0;           // how many times play() started (so a reader can tell plays apart)
    this.resetStats();
  }

  resetStats() {
    this.drawTimes = [];      // performance.now() of each frame drawn while playing
    this.stalls = 0;
    this.stallLog = [];       // {frame, gapMs, waitedMs} of each stall
    this.drawMs = [];         // time the page took to draw each frame
  }

  /** {play, frame, drawn, seconds, fps, stalls, worstGapMs, drawMs, clipFps, stallLog} over
   * the frames drawn while playing (`play`: which play; `frame`: where it stopped). */
  stats() {
    const t = this.drawTimes;
    const seconds = t.length > 1 ? (t[t.length - 1] - t[0]) / 1000 : 0;
    let worst = 0;
    for (let i = 1; i < t.length; i += 1) worst = Math.max(worst, t[i] - t[i - 1]);
    const drawMs = this.drawMs.length ? this.drawMs.reduce((a, b) => a + b, 0) / this.drawMs.length : 0;
    return { play: this.plays, frame: this.frame, drawn: t.length, drawMs: Math.round(drawMs * 10) / 10, seconds, fps: seconds > 0 ? (t.length - 1) / seconds : 0,
             stalls: this.stalls, worstGapMs: Math.round(worst), clipFps: this.fps, stallLog: this.stallLog.slice(0, 20) };
  }

  /** Show frame `index` (clamped) as soon as it is decoded; stops playing. */
  seek(index, { keepPlaying = false } = {}) {
    index = Math.max(0, Math.min(this.count - 1, Math.round(index)));
    if (!keepPlaying) this.pause();
    this.frame = index;
    this.ring.moveTo(index);
    const token = ++this.seekToken;
    const image = this.ring.ready(index);
    if (image) this.drawFn(index, image);
    else {
      this.drawFn(index, null);  // the boxes at once; the picture when it arrives
      this.ring.load(index).then((img) => { if (token === this.seekToken) this.drawFn(index, img); }, () => {});
    }
    if (this.playing) this.due = performance.now() + 1000 / this.fps;
  }

  toggle() { if (this.playing) this.pause(); else this.play(); }

  play() {
    if (this.playing) return;
    if (this.frame >= this.count - 1) this.seek(0);
    this.playing = true;
    this.plays += 1;
    this.resetStats();
    this.waitingSince = 0;
    this.stateFn(true);
    // Like a video player: buffer a few frames before the clock starts (not a stall).
    const startedAt = performance.now();
    this.buffering = true;
    this.ring.moveTo(this.frame);
    const tick = (now) => {
      if (!this.playing) return;
      this.raf = requestAnimationFrame(tick);
      if (this.buffering) {
        const wanted = Math.min(START_BUFFER, this.count - 1 - this.frame);
        let ready = 0;
        for (let k = this.frame; ready < wanted; ready += 1) {
          k = this.ring.nearestPicture(k + 1);
          if (!this.ring.ready(k)) break;
        }
        if (ready < wanted && now - startedAt < START_WAIT_MS) return;
        this.buffering = false;
        this.due = now + 1000 / this.fps;
        return;
      }
      if (now < this.due) return;
      const next = this.ring.nearestPicture(this.frame + 1);
      if (next >= this.count) { this.pause(); this.ended(); return; }
      const image = this.ring.ready(next);
      if (!image) {
        if (!this.waitingSince) this.waitingSince = now;
        this.ring.moveTo(this.frame);
        if (now - this.waitingSince > GIVE_UP_MS) { this.pause(); this.gaveUp(next); }
        return;
      }
      const interval = 1000 / this.fps;
      const last = this.drawTimes[this.drawTimes.length - 1];
      if (last !== undefined && now - last > 2 * interval) {
        this.stalls += 1;
        this.stallLog.push({ frame: next, gapMs: Math.round(now - last), waitedMs: this.waitingSince ? Math.round(now - this.waitingSince) : 0 });
      }
      this.frame = next;
      this.seekToken += 1;
      this.ring.moveTo(next);
      this.drawTimes.push(now);
      const started = performance.now();
      this.drawFn(next, image);
      this.drawMs.push(performance.now() - started);
      // On time: the next frame is due one interval after this one was; after a wait (or a
      // slow tab) it is due one interval from now, so that no frames are rushed through.
      this.due = this.waitingSince || now - this.due > interval ? now + interval : this.due + interval;
      this.waitingSince = 0;
    };
    this.raf = requestAnimationFrame(tick);
  }

  pause() {
    if (!this.playing) return;
    this.playing = false;
    cancelAnimationFrame(this.raf);
    this.stateFn(false);
  }
}
