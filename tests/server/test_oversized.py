"""A 3 MB body (limit 2 MiB) gets a readable 413 from every common client, not a broken pipe."""

import http.client
import json
import shutil
import subprocess
import urllib.error
import urllib.request

import pytest

BODY = b'{"contacts": [' + b" " * (3 * 1024 * 1024) + b"]}"


def test_urllib(server):
    request = urllib.request.Request(f"http://127.0.0.1:{server}/v1/optimize", data=BODY,
                                     headers={"Content-Type": "application/json"})
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(request, timeout=30)
    assert e.value.code == 413
    assert json.loads(e.value.read())["errors"][0]["message"].startswith("body of")


def test_http_client(server):
    connection = http.client.HTTPConnection("127.0.0.1", server, timeout=30)
    connection.request("POST", "/v1/optimize", body=BODY, headers={"Content-Type": "application/json"})
    response = connection.getresponse()
    assert response.status == 413 and json.loads(response.read())["status"] == 413


@pytest.mark.skipif(shutil.which("curl") is None, reason="curl is not installed")
@pytest.mark.parametrize("expect", [True, False])
def test_curl(server, tmp_path, expect):
    body = tmp_path / "big.json"
    body.write_bytes(BODY)
    command = ["curl", "-s", "-o", "/dev/null", "-w", "%{http_code}", "-H", "Content-Type: application/json",
               "--data-binary", f"@{body}", f"http://127.0.0.1:{server}/v1/optimize"]
    if not expect:
        command[1:1] = ["-H", "Expect:"]
    result = subprocess.run(command, capture_output=True, timeout=60)
    assert result.stdout == b"413"


def test_streamed_body_over_the_limit(server):
    connection = http.client.HTTPConnection("127.0.0.1", server, timeout=30)
    chunks = (BODY[i:i + 65536] for i in range(0, len(BODY), 65536))
    connection.request("POST", "/v1/optimize", body=chunks, headers={"Content-Type": "application/json"},
                       encode_chunked=True)
    assert connection.getresponse().status == 413
