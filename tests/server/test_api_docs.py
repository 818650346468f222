"""/docs works without internet: Swagger UI is served from the installed package, not a CDN."""

import re

from fastapi.testclient import TestClient

from server.app import create_app
from server.settings import Settings


def test_docs_page_and_its_assets_are_served_locally(tmp_path) -> None:
    app = create_app(Settings(data_dir=tmp_path, demo=False, viewer=False))
    with TestClient(app) as client:
        page = client.get("/docs")
        assert page.status_code == 200
        urls = re.findall(r'(?:src|href)="([^"]+)"', page.text)
        assert urls and all(u.startswith("/") for u in urls), urls  # nothing from another host
        for url in urls:
            asset = client.get(url)
            assert asset.status_code == 200 and len(asset.content) > 100, url
        assert client.get("/openapi.json").json()["info"]["title"] == "psotrack"
