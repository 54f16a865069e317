"""A local stand-in for the Hugging Face Hub HTTP API, for push/pull tests without network.

Serves, on 127.0.0.1, exactly the subset of endpoints that ``huggingface_hub`` (1.x) calls for
LeRobot's ``LeRobotDataset.push_to_hub`` and ``LeRobotDataset(repo_id, root=...)`` downloads:

==========================================================  =====================================
``POST /api/repos/create``                                  create_repo (409 + url if it exists)
``POST /api/validate-yaml``                                 README (dataset card) metadata check
``GET  /api/whoami-v2``                                     token owner
``GET  /api/{type}s/{repo}[/revision/{rev}]``               repo_info / dataset_info (sha, siblings)
``GET  /api/{type}s/{repo}/refs``                           list_repo_refs (branches, tags)
``GET  /api/{type}s/{repo}/tree/{rev}[/{path}]``            list_repo_tree (recursive)
``POST /api/{type}s/{repo}/paths-info/{rev}``               get_paths_info
``POST /api/{type}s/{repo}/preupload/{rev}``                upload modes: ``lfs`` for binary files, else ``regular``
``POST /{type}s/{repo}.git/info/lfs/objects/batch``         LFS batch (``basic`` transfer)
``PUT  /_lfs/{oid}``                                        LFS object upload
``POST /api/{type}s/{repo}/commit/{rev}``                   create_commit (ndjson: file, lfsFile, deleted*)
``POST /api/{type}s/{repo}/branch/{branch}``                create_branch
``POST /api/{type}s/{repo}/tag/{rev}``, ``DELETE .../tag/{tag}``  create_tag / delete_tag
``HEAD|GET /{type}s/{repo}/resolve/{rev}/{path}``           file metadata and download
``GET  /_fake/state``                                       (test only) repos, visibility, refs, files
==========================================================  =====================================

Every request is appended to ``--log`` as ``METHOD /path`` (unknown routes answer 404 and are logged
with ``UNHANDLED``), so a test can state which endpoints its calls really used. It is not the Hub:
no Xet storage (run clients with ``HF_HUB_DISABLE_XET=1``), no auth checks beyond refusing anonymous
reads of private repos, no pagination, no git history beyond parent links.

Run: ``python tests/fake_hub.py --port 0 --log hub.log`` (prints ``PORT <n>`` once listening).
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import json
import re
import threading
import time
import uuid
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, unquote, urlparse

BINARY_SUFFIXES = (".parquet", ".mp4", ".png", ".safetensors", ".bin")
REPO = r"(?P<type>dataset|model|space)s/(?P<repo>[^/]+/[^/]+?)"


def git_blob_sha1(data: bytes) -> str:
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


class Repo:
    def __init__(self, repo_id: str, repo_type: str, private: bool):
        self.repo_id, self.repo_type, self.private = repo_id, repo_type, private
        self.commits: dict[str, dict[str, dict]] = {}  # sha -> {path: {"data" | "lfs_oid", "size"}}
        self.branches: dict[str, str] = {}
        self.tags: dict[str, str] = {}
        sha = self._new_commit({".gitattributes": {"data": b"*.parquet filter=lfs diff=lfs merge=lfs -text\n"
                                                           b"*.mp4 filter=lfs diff=lfs merge=lfs -text\n"}})
        self.branches["main"] = sha

    def _new_commit(self, files: dict) -> str:
        sha = uuid.uuid4().hex + uuid.uuid4().hex[:8]
        self.commits[sha] = files
        return sha

    def resolve(self, rev: str) -> str | None:
        rev = unquote(rev)
        if rev in self.branches:
            return self.branches[rev]
        if rev in self.tags:
            return self.tags[rev]
        return rev if rev in self.commits else None


class FakeHub:
    def __init__(self, log_path: str | None):
        self.repos: dict[tuple[str, str], Repo] = {}
        self.lfs: dict[str, bytes] = {}
        self.lock = threading.Lock()
        self.log_path = log_path

    def log(self, line: str) -> None:
        if self.log_path:
            with self.lock, open(self.log_path, "a") as f:
                f.write(line + "\n")


def make_handler(hub: FakeHub):
    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def log_message(self, *args):  # quiet
            pass

        # ---------------------------------------------------------- helpers
        @property
        def base(self) -> str:
            return f"http://{self.headers.get('Host')}"

        def body(self) -> bytes:
            n = int(self.headers.get("Content-Length") or 0)
            return self.rfile.read(n) if n else b""

        def send(self, status: int, payload=None, headers: dict | None = None, raw: bytes | None = None,
                 head: bool = False):
            data = raw if raw is not None else (b"" if payload is None else json.dumps(payload).encode())
            self.send_response(status)
            if raw is None:
                self.send_header("Content-Type", "application/json")
            for k, v in (headers or {}).items():
                self.send_header(k, v)
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            if not head:
                self.wfile.write(data)

        def error(self, status: int, message: str, code: str | None = None):
            headers = {"X-Error-Message": message}
            if code:
                headers["X-Error-Code"] = code
            self.send(status, {"error": message}, headers)

        def repo(self, m, must_exist=True) -> Repo | None:
            repo = hub.repos.get((m["type"], m["repo"]))
            if repo is None and must_exist:
                self.error(404, f"Repository {m['repo']} not found", "RepoNotFound")
                return None
            if repo is not None and repo.private and not self.headers.get("Authorization"):
                self.error(404, f"Repository {m['repo']} not found", "RepoNotFound")
                return None
            return repo

        def commit_of(self, repo: Repo, rev: str):
            sha = repo.resolve(rev)
            if sha is None:
                self.error(404, f"Invalid rev id: {rev}", "RevisionNotFound")
            return sha

        def file_bytes(self, entry: dict) -> bytes:
            return entry["data"] if "data" in entry else hub.lfs[entry["lfs_oid"]]

        def tree_entry(self, path: str, entry: dict) -> dict:
            data = self.file_bytes(entry)
            out = {"type": "file", "path": path, "size": len(data), "oid": git_blob_sha1(data)}
            if "lfs_oid" in entry:
                out["lfs"] = {"oid": entry["lfs_oid"], "size": len(data), "pointerSize": 134}
            return out

        # ---------------------------------------------------------- dispatch
        def route(self, method: str):
            url = urlparse(self.path)
            path, query = url.path, parse_qs(url.query)
            hub.log(f"{method} {path}")
            for pattern, name in ROUTES.get(method, []):
                m = re.fullmatch(pattern, path)
                if m:
                    with hub.lock:
                        return getattr(self, name)(m, query)
            hub.log(f"UNHANDLED {method} {path}")
            self.error(404, f"fake hub: no route for {method} {path}")

        def do_GET(self):
            self.route("GET")

        def do_HEAD(self):
            self.route("HEAD")

        def do_POST(self):
            self.route("POST")

        def do_PUT(self):
            self.route("PUT")

        def do_DELETE(self):
            self.route("DELETE")

        # ---------------------------------------------------------- endpoints
        def create_repo(self, m, q):
            p = json.loads(self.body() or b"{}")
            repo_id = f"{p.get('organization') or 'tester'}/{p['name']}"
            rtype = p.get("type") or "model"
            url = f"{self.base}/{rtype}s/{repo_id}" if rtype != "model" else f"{self.base}/{repo_id}"
            if (rtype, repo_id) in hub.repos:
                return self.send(409, {"error": "You already created this repo", "url": url})
            private = p.get("visibility") == "private" or bool(p.get("private"))
            hub.repos[(rtype, repo_id)] = Repo(repo_id, rtype, private)
            self.send(200, {"url": url, "name": repo_id})

        def validate_yaml(self, m, q):
            self.body()
            self.send(200, {"errors": [], "warnings": []})

        def whoami(self, m, q):
            self.send(200, {"type": "user", "name": "tester", "orgs": [],
                            "auth": {"accessToken": {"role": "write"}}})

        def repo_info(self, m, q):
            repo = self.repo(m)
            if repo is None:
                return
            sha = self.commit_of(repo, m["rev"] or "main")
            if sha is None:
                return
            files = repo.commits[sha]
            self.send(200, {"id": repo.repo_id, "_id": repo.repo_id, "sha": sha, "private": repo.private,
                            "siblings": [{"rfilename": p} for p in sorted(files)], "tags": [],
                            "disabled": False, "gated": False, "downloads": 0, "likes": 0,
                            "lastModified": time.strftime("%Y-%m-%dT%H:%M:%S.000Z", time.gmtime()),
                            "author": repo.repo_id.split("/")[0]})

        def refs(self, m, q):
            repo = self.repo(m)
            if repo is None:
                return
            fmt = lambda kind, refs: [{"name": n, "ref": f"refs/{kind}/{n}", "targetCommit": s} for n, s in refs.items()]  # noqa: E731
            self.send(200, {"branches": fmt("heads", repo.branches), "tags": fmt("tags", repo.tags), "converts": []})

        def tree(self, m, q):
            repo = self.repo(m)
            if repo is None:
                return
            sha = self.commit_of(repo, m["rev"])
            if sha is None:
                return
            prefix = (unquote(m["path"]).strip("/") + "/") if m["path"] else ""
            recursive = q.get("recursive", ["false"])[0].lower() in ("true", "1")
            entries, dirs = [], set()
            for path, entry in sorted(repo.commits[sha].items()):
                if not path.startswith(prefix):
                    continue
                rest = path[len(prefix):]
                parts = rest.split("/")
                for i in range(1, len(parts)):
                    d = prefix + "/".join(parts[:i])
                    if (recursive or i == 1) and d not in dirs:
                        dirs.add(d)
                        entries.append({"type": "directory", "path": d, "oid": hashlib.sha1(d.encode()).hexdigest(), "size": 0})
                if recursive or len(parts) == 1:
                    entries.append(self.tree_entry(path, entry))
            self.send(200, entries)

        def paths_info(self, m, q):
            repo = self.repo(m)
            if repo is None:
                return
            sha = self.commit_of(repo, m["rev"])
            if sha is None:
                return
            raw = self.body().decode()
            paths = json.loads(raw).get("paths", []) if raw.startswith("{") else parse_qs(raw).get("paths", [])
            files = repo.commits[sha]
            self.send(200, [self.tree_entry(p, files[p]) for p in paths if p in files])

        def preupload(self, m, q):
            repo = self.repo(m)
            if repo is None:
                return
            p = json.loads(self.body())
            sha = repo.resolve(m["rev"]) or repo.branches["main"]
            out = []
            for f in p.get("files", []):
                mode = "lfs" if f["path"].endswith(BINARY_SUFFIXES) and f.get("size", 0) > 0 else "regular"
                existing = repo.commits[sha].get(f["path"])
                oid = None
                if existing is not None:
                    oid = existing.get("lfs_oid") or git_blob_sha1(existing["data"])
                out.append({"path": f["path"], "uploadMode": mode, "shouldIgnore": False, "oid": oid})
            self.send(200, {"files": out, "commitOid": sha})

        def lfs_batch(self, m, q):
            p = json.loads(self.body())
            objects = []
            for o in p["objects"]:
                obj = {"oid": o["oid"], "size": o["size"], "authenticated": True}
                if o["oid"] not in hub.lfs:
                    obj["actions"] = {"upload": {"href": f"{self.base}/_lfs/{o['oid']}"}}
                objects.append(obj)
            self.send(200, {"transfer": "basic", "objects": objects, "hash_algo": "sha256"},
                      {"Content-Type": "application/vnd.git-lfs+json"})

        def lfs_put(self, m, q):
            data = self.body()
            if hashlib.sha256(data).hexdigest() != m["oid"]:
                return self.error(400, "LFS object does not match its oid")
            hub.lfs[m["oid"]] = data
            self.send(200, {})

        def commit(self, m, q):
            repo = self.repo(m)
            if repo is None:
                return
            branch = unquote(m["rev"])
            if branch not in repo.branches:
                return self.error(404, f"Invalid rev id: {branch}", "RevisionNotFound")
            files = dict(repo.commits[repo.branches[branch]])
            for line in self.body().splitlines():
                if not line.strip():
                    continue
                item = json.loads(line)
                key, v = item["key"], item["value"]
                if key == "file":
                    files[v["path"]] = {"data": base64.b64decode(v["content"])}
                elif key == "lfsFile":
                    if v["oid"] not in hub.lfs:
                        return self.error(422, f"LFS object {v['oid']} was never uploaded")
                    files[v["path"]] = {"lfs_oid": v["oid"]}
                elif key == "deletedFile":
                    files.pop(v["path"], None)
                elif key == "deletedFolder":
                    for p in [p for p in files if p.startswith(v["path"].rstrip("/") + "/")]:
                        files.pop(p)
            sha = repo._new_commit(files)
            repo.branches[branch] = sha
            url = f"{self.base}/{repo.repo_type}s/{repo.repo_id}/commit/{sha}"
            self.send(200, {"commitUrl": url, "commitOid": sha, "pullRequestUrl": None, "success": True})

        def create_branch(self, m, q):
            repo = self.repo(m)
            if repo is None:
                return
            p = json.loads(self.body() or b"{}")
            branch = unquote(m["branch"])
            if branch in repo.branches:
                return self.error(409, "Reference already exists")
            sha = repo.resolve(p.get("startingPoint") or "main")
            repo.branches[branch] = sha
            self.send(200, {})

        def create_tag(self, m, q):
            repo = self.repo(m)
            if repo is None:
                return
            p = json.loads(self.body() or b"{}")
            sha = self.commit_of(repo, m["rev"])
            if sha is None:
                return
            if p["tag"] in repo.tags:
                return self.error(409, "Tag already exists")
            repo.tags[p["tag"]] = sha
            self.send(200, {})

        def delete_tag(self, m, q):
            repo = self.repo(m)
            if repo is None:
                return
            tag = unquote(m["tag"])
            if tag not in repo.tags:
                return self.error(404, f"Invalid rev id: {tag}", "RevisionNotFound")
            del repo.tags[tag]
            self.send(200, {})

        def resolve_file(self, m, q, head=False):
            repo = self.repo(m)
            if repo is None:
                return
            sha = self.commit_of(repo, m["rev"])
            if sha is None:
                return
            path = unquote(m["path"])
            entry = repo.commits[sha].get(path)
            if entry is None:
                return self.error(404, f"Entry not found: {path}", "EntryNotFound")
            data = self.file_bytes(entry)
            headers = {"X-Repo-Commit": sha, "ETag": f'"{git_blob_sha1(data)}"',
                       "Content-Type": "application/octet-stream"}
            if "lfs_oid" in entry:
                headers.update({"X-Linked-Etag": f'"{entry["lfs_oid"]}"', "X-Linked-Size": str(len(data)),
                                "ETag": f'"{entry["lfs_oid"]}"'})
            self.send(200, raw=data, headers=headers, head=head)

        def resolve_head(self, m, q):
            self.resolve_file(m, q, head=True)

        def state(self, m, q):
            self.send(200, {f"{t}s/{r.repo_id}": {
                "private": r.private, "branches": r.branches, "tags": r.tags,
                "files": sorted(r.commits[r.branches["main"]]),
            } for (t, _), r in hub.repos.items()})

    return Handler


REV = r"(?P<rev>[^/]+)"
ROUTES: dict[str, list[tuple[str, str]]] = {
    "GET": [
        (r"/api/whoami-v2", "whoami"),
        (rf"/api/{REPO}/refs", "refs"),
        (rf"/api/{REPO}/tree/{REV}(?P<path>/.*)?", "tree"),
        (rf"/api/{REPO}(?:/revision/{REV})?", "repo_info"),
        (rf"/{REPO}/resolve/{REV}/(?P<path>.+)", "resolve_file"),
        (r"/_fake/state", "state"),
    ],
    "HEAD": [(rf"/{REPO}/resolve/{REV}/(?P<path>.+)", "resolve_head")],
    "POST": [
        (r"/api/repos/create", "create_repo"),
        (r"/api/validate-yaml", "validate_yaml"),
        (rf"/api/{REPO}/preupload/{REV}", "preupload"),
        (rf"/api/{REPO}/paths-info/{REV}", "paths_info"),
        (rf"/api/{REPO}/commit/{REV}", "commit"),
        (rf"/api/{REPO}/branch/(?P<branch>[^/]+)", "create_branch"),
        (rf"/api/{REPO}/tag/{REV}", "create_tag"),
        (rf"/{REPO}\.git/info/lfs/objects/batch", "lfs_batch"),
    ],
    "PUT": [(r"/_lfs/(?P<oid>[0-9a-f]{64})", "lfs_put")],
    "DELETE": [(rf"/api/{REPO}/tag/(?P<tag>[^/]+)", "delete_tag")],
}


def serve(port: int = 0, log_path: str | None = None) -> ThreadingHTTPServer:
    hub = FakeHub(log_path)
    server = ThreadingHTTPServer(("127.0.0.1", port), make_handler(hub))
    server.hub = hub
    return server


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, default=0)
    parser.add_argument("--log", default=None)
    args = parser.parse_args()
    server = serve(args.port, args.log)
    print(f"PORT {server.server_address[1]}", flush=True)
    server.serve_forever()


if __name__ == "__main__":
    main()
