// What the page knows from the server; each module updates its own part.

export const state = {
  videos: [],         // GET /api/videos
  catalog: null,      // GET /api/params
  jobs: new Map(),    // job_id -> GET /api/jobs item
};

export const videoById = (id) => state.videos.find((v) => v.video_id === id);

export const jobTitle = (job) => job.video_name || job.sample || job.video_id;
