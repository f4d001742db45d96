# graspforce service image: python:3.11-slim, dependencies in their own layer, non-root, healthcheck on /healthz.

# The package's wheel, its compiled kernels (solver/conic/_kkt.pyx, solver/conic/_interior_point.pyx,
# solver/_grasp_kernels.pyx) built with Cython and a C compiler that stay in this stage: the service image gets the
# wheel alone.
FROM docker.io/library/python:3.11-slim AS wheel
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
RUN apt-get update && apt-get install -y --no-install-recommends gcc libc6-dev \
 && { python -c "import os, sys, sysconfig; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()['include'], 'Python.h')))" \
      || apt-get install -y --no-install-recommends python3-dev; } \
 && rm -rf /var/lib/apt/lists/*
COPY pyproject.toml README.md /tmp/src/
COPY graspforce /tmp/src/graspforce
COPY app /tmp/src/app
COPY solver /tmp/src/solver
COPY schemas /tmp/src/schemas
RUN python -m pip wheel --no-deps --wheel-dir /tmp/wheels /tmp/src

FROM docker.io/library/python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    OPENBLAS_NUM_THREADS=1 \
    OMP_NUM_THREADS=1 \
    MKL_NUM_THREADS=1 \
    HOST=0.0.0.0 \
    PORT=8000 \
    WORKERS=2

WORKDIR /srv/graspforce

# Hand models (URDF/MJCF through Pinocchio, ~480 MB) are included unless built with --build-arg WITH_MODELS=0.
ARG WITH_MODELS=1

# Pinocchio's wheels link against OpenMP's runtime, which the slim image does not ship.
RUN if [ "$WITH_MODELS" = "1" ]; then \
      apt-get update && apt-get install -y --no-install-recommends libgomp1 && rm -rf /var/lib/apt/lists/*; \
    fi

# Dependencies first (the library, the `server` extra and, unless WITH_MODELS=0, `models`): this layer is rebuilt
# only when pyproject.toml (or WITH_MODELS) changes.
COPY pyproject.toml README.md /tmp/src/
RUN cd /tmp/src && python -c "import os, tomllib; p = tomllib.load(open('pyproject.toml', 'rb'))['project']; extras = p['optional-dependencies']; deps = p['dependencies'] + extras['server'] + (extras['models'] if os.environ.get('WITH_MODELS') == '1' else []); open('/tmp/requirements.txt', 'w').write('\n'.join(deps))" \
 && python -m pip install -r /tmp/requirements.txt \
 && rm -r /tmp/requirements.txt /tmp/src

# The application itself, installed as the one package graspforce from the wheel stage's wheel; nothing of the
# sources is in the working directory to shadow it. app/static/node_modules holds the viewer's three.js, installed
# from the npm registry by the Makefile (`make install`) from the pinned package-lock.json.
COPY --from=wheel /tmp/wheels /tmp/wheels
RUN python -m pip install --no-deps /tmp/wheels/graspforce-*.whl \
 && rm -rf /tmp/wheels \
 && useradd --system --uid 10001 --no-create-home --shell /usr/sbin/nologin graspforce

USER 10001
EXPOSE 8000

# No curl in the image: the healthcheck uses Python's standard library.
HEALTHCHECK --interval=15s --timeout=3s --start-period=20s --retries=3 \
  CMD ["python", "-c", "import os, sys, urllib.request; sys.exit(0 if urllib.request.urlopen(f\"http://127.0.0.1:{os.environ.get('PORT', '8000')}/healthz\", timeout=2).status == 200 else 1)"]

# exec form through sh so PORT/WORKERS expand, and `exec` makes uvicorn PID 1: SIGTERM stops it cleanly.
CMD ["sh", "-c", "exec uvicorn graspforce.app.main:app --host \"$HOST\" --port \"$PORT\" --workers \"$WORKERS\" --no-access-log --timeout-graceful-shutdown 10"]
