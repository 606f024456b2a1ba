"""A bounded HTTP server for tests: serves --root on 127.0.0.1 (a free port, written to
--port-file), honours single Range requests (bytes=N-) as curl's resume sends them, logs each
request ("path range") to --log, and can cut the first transfer after --cut-after bytes.
--ignore-range answers every request with the whole file (200), as servers without Range do.
Exits by itself after --lifetime seconds, so no test leaves it behind."""
import argparse
import http.server
import os
import threading


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--root", required=True)
    ap.add_argument("--port-file", required=True)
    ap.add_argument("--log", required=True)
    ap.add_argument("--cut-after", type=int, default=-1)
    ap.add_argument("--ignore-range", action="store_true")
    ap.add_argument("--lifetime", type=float, default=300)
    args = ap.parse_args()
    state = {"cut": args.cut_after}

    class Handler(http.server.BaseHTTPRequestHandler):
        def log_message(self, *unused):
            pass

        def do_GET(self):
            wanted = self.headers.get("Range", "")
            with open(args.log, "a") as log:
                log.write(f"{self.path} {wanted or '-'}\n")
            path = os.path.join(args.root, self.path.lstrip("/"))
            if "/.." in self.path or not os.path.isfile(path):
                self.send_error(404)
                return
            size = os.path.getsize(path)
            start = 0
            if wanted.startswith("bytes=") and wanted.endswith("-") and not args.ignore_range:
                start = int(wanted[6:-1])
                if start >= size:
                    self.send_error(416)
                    return
                self.send_response(206)
                self.send_header("Content-Range", f"bytes {start}-{size - 1}/{size}")
            else:
                self.send_response(200)
            self.send_header("Content-Length", str(size - start))
            self.send_header("Accept-Ranges", "bytes")
            self.end_headers()
            with open(path, "rb") as f:
                f.seek(start)
                body = f.read()
            if state["cut"] >= 0:
                body, state["cut"] = body[: state["cut"]], -1
                self.wfile.write(body)
                self.wfile.flush()
                self.close_connection = True
                return
            self.wfile.write(body)

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    with open(args.port_file + ".tmp", "w") as f:
        f.write(str(server.server_address[1]))
    os.replace(args.port_file + ".tmp", args.port_file)
    threading.Timer(args.lifetime, server.shutdown).start()
    server.serve_forever()


if __name__ == "__main__":
    main()
