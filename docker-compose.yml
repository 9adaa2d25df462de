# fleetrec on Docker Compose: PostgreSQL, a one-shot schema upgrade, the fleet server, a Dask
# cluster for the build of the policy library and the rating database, and a simulated fleet.
#
#   docker compose up -d             # db, migrate, server :8000, scheduler :8786/:8787, 2 workers
#   docker compose run --rm build    # build the library and R on the Dask cluster (profile "build")
#   docker compose run --rm server fleetrec tokens create --role operator   # prints a token
#   FLEETREC_OPERATOR_TOKEN=<token> docker compose --profile fleet up robots
#
# No secret is committed here: the database password is `${POSTGRES_PASSWORD:-fleetrec}`, a
# development default. For anything else set POSTGRES_PASSWORD (URL-safe characters, since it goes
# into the database URL) in the environment or in an uncommitted .env file beside this one. The
# operator token comes from the environment alone.

# The database URL, written once and used by every fleetrec service below.
x-database-url: &database-url postgresql://fleetrec:${POSTGRES_PASSWORD:-fleetrec}@db:5432/fleetrec

# One image, built from ./Dockerfile, for every fleetrec service (the Dask workers import the build
# tasks from it). Settings come from the environment where fleetrec reads them (FLEETREC_*).
x-fleetrec: &fleetrec
  image: fleetrec:latest
  build: .
  environment:
    FLEETREC_DATABASE_URL: *database-url

services:
  db:
    image: postgres:16
    environment:
      POSTGRES_USER: fleetrec
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-fleetrec}
      POSTGRES_DB: fleetrec
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U fleetrec -d fleetrec"]
      interval: 5s
      timeout: 5s
      retries: 10
      start_period: 10s
    restart: unless-stopped

  # Bring the schema to the newest revision, then exit; the server waits for it.
  migrate:
    <<: *fleetrec
    command: [fleetrec, db, upgrade, --db, *database-url]
    depends_on:
      db:
        condition: service_healthy
    restart: "no"

  server:
    <<: *fleetrec
    command:
      [fleetrec, serve, --db, *database-url, --host, 0.0.0.0, --port, "8000", --workers, "4"]
    depends_on:
      migrate:
        condition: service_completed_successfully
    ports:
      - "8000:8000"
    healthcheck:
      # curl is not in the image: python's urllib fails on a refused connection or a non-2xx
      test:
        - CMD
        - python
        - -c
        - import urllib.request; urllib.request.urlopen('http://localhost:8000/health', timeout=4)
      interval: 10s
      timeout: 5s
      retries: 5
      start_period: 60s
    restart: unless-stopped

  # Dask scheduler: clients on 8786, the dashboard on 8787.
  scheduler:
    <<: *fleetrec
    command: [dask, scheduler, --port, "8786", --dashboard-address, ":8787"]
    ports:
      - "8786:8786"
      - "8787:8787"
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - import urllib.request; urllib.request.urlopen('http://localhost:8787/health', timeout=4)
      interval: 10s
      timeout: 5s
      retries: 5
      start_period: 20s
    restart: unless-stopped

  # One single-threaded process per container; scale with `docker compose up --scale worker=N`.
  worker:
    <<: *fleetrec
    command:
      [dask, worker, "tcp://scheduler:8786", --nworkers, "1", --nthreads, "1",
       --dashboard-address, ":8789"]
    depends_on:
      scheduler:
        condition: service_healthy
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - import urllib.request; urllib.request.urlopen('http://localhost:8789/health', timeout=4)
      interval: 10s
      timeout: 5s
      retries: 5
      start_period: 20s
    deploy:
      replicas: 2
    restart: unless-stopped

  # One-shot build of the policy library, the rating matrix and the test bank on the cluster
  # (resumable: run it again after an interruption). For other sizes give the whole command, e.g.
  # `docker compose run --rm build fleetrec build --scheduler tcp://scheduler:8786 --train-rooms 200`
  # (the database then comes from FLEETREC_DATABASE_URL).
  build:
    <<: *fleetrec
    profiles: [build]
    command: [fleetrec, build, --db, *database-url, --scheduler, "tcp://scheduler:8786"]
    depends_on:
      migrate:
        condition: service_completed_successfully
      worker:
        condition: service_healthy
    restart: "no"

  # A simulated fleet of robots against the server. The operator token is made with
  #   docker compose run --rm server fleetrec tokens create --role operator
  # that is `fleetrec tokens create --db URL --role operator` with URL from FLEETREC_DATABASE_URL,
  # postgresql://fleetrec:<POSTGRES_PASSWORD>@db:5432/fleetrec, and passed as
  # FLEETREC_OPERATOR_TOKEN. Compose reads the whole file even when this profile is off, so an
  # unset token only draws a warning there; here it leaves --token without its value, which the
  # command line refuses at once.
  robots:
    <<: *fleetrec
    profiles: [fleet]
    # The robots' outboxes live on a volume: a fleet stopped and started again (same --name)
    # sends what it had not delivered and goes on where it stopped.
    command: >-
      fleetrec fleet --server http://server:8000 --token ${FLEETREC_OPERATOR_TOKEN}
      --robots 20 --trials 50 --name compose-fleet --state /home/fleetrec/state
    volumes:
      - robot-state:/home/fleetrec/state
    depends_on:
      server:
        condition: service_healthy
    restart: "no"

volumes:
  pgdata:
  robot-state:
