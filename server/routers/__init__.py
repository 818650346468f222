"""One router per resource; `app.create_app` mounts them under /api."""
