# One image for every fleetrec service of docker-compose.yml: the schema upgrade, the fleet server,
# the Dask scheduler and workers (which import fleetrec's build tasks), the build job and the
# simulated fleet. Each service names its command; alone, the image prints the CLI's help.
#
#   docker build -t fleetrec:latest .
#   docker run --rm fleetrec:latest fleetrec simulate --room generated:0:3 --runs 3
FROM python:3.11-slim

# numba caches compiled kernels beside the sources, which the non-root user cannot write.
ENV PYTHONUNBUFFERED=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_ROOT_USER_ACTION=ignore \
    NUMBA_CACHE_DIR=/tmp/numba-cache

# No compiler needed: numba/llvmlite, psycopg[binary], uvloop and the rest ship manylinux wheels.
WORKDIR /src
COPY pyproject.toml README.md ./
COPY formats/ formats/
COPY simulator/ simulator/
COPY recommend/ recommend/
COPY server/ server/
COPY migrations/ migrations/
COPY robot_client/ robot_client/
COPY fleetrec/ fleetrec/
# A regular (not editable) install; bokeh only serves the Dask dashboard on :8787.
RUN pip install --no-cache-dir . "bokeh>=3.1" \
    && rm -rf /src

RUN useradd --create-home --uid 10001 fleetrec
USER fleetrec
WORKDIR /home/fleetrec
# the robots' outboxes (a named volume mounted here starts owned by the fleetrec user)
RUN mkdir -p /home/fleetrec/state

EXPOSE 8000 8786 8787
# No ENTRYPOINT, so `docker compose run --rm server fleetrec tokens create ...` works as written.
# No HEALTHCHECK either: the image runs several roles, and compose gives each its own.
CMD ["fleetrec", "--help"]
