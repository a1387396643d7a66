# lgsf job service with a persistent data volume.
#   LGSF_API_TOKENS=change-me docker compose up -d --build
#   curl -H 'Authorization: Bearer change-me' -F file=@scan.ply http://127.0.0.1:8080/jobs
#
# Profile `cluster`: the scale-out mode on one machine (deploy/multi-host.md): PostgreSQL,
# an S3-compatible store (MinIO), one API service on port 8090 and N worker services.
#   LGSF_API_TOKENS=change-me docker compose --profile cluster up -d --build --scale lgsf-worker=3 lgsf-api lgsf-worker
services:
  lgsf:
    build:
      context: .
      dockerfile: deploy/Dockerfile
    image: lgsf:latest
    restart: unless-stopped
    environment:
      # Required: the container listens on 0.0.0.0 and refuses to start without tokens.
      LGSF_API_TOKENS: ${LGSF_API_TOKENS:?set LGSF_API_TOKENS}
      LGSF_WORKERS: ${LGSF_WORKERS:-1}
      LGSF_KEEP_RESULTS: ${LGSF_KEEP_RESULTS:-7d}
    ports:
      # Published on the host's loopback only; put a TLS proxy in front for remote use.
      - "127.0.0.1:8080:8080"
    volumes:
      - lgsf-data:/var/lib/lgsf
    # Running fits get shutdown_timeout (30 s) to finish on SIGTERM, then are re-queued.
    stop_grace_period: 45s
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/health"]
      interval: 15s
      timeout: 3s
      start_period: 10s
      retries: 3

  postgres:
    profiles: [cluster]
    image: postgres:16-bookworm
    restart: unless-stopped
    environment:
      POSTGRES_USER: lgsf
      POSTGRES_PASSWORD: ${LGSF_DB_PASSWORD:-lgsf}
      POSTGRES_DB: lgsf
    volumes:
      - lgsf-postgres:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "lgsf"]
      interval: 5s
      timeout: 3s
      retries: 10

  minio:
    profiles: [cluster]
    image: minio/minio:latest
    command: ["server", "/data"]
    restart: unless-stopped
    environment:
      MINIO_ROOT_USER: lgsf
      MINIO_ROOT_PASSWORD: ${LGSF_S3_SECRET:-lgsf-secret}
    volumes:
      - lgsf-objects:/data
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 5s
      timeout: 3s
      retries: 10

  minio-bucket:
    profiles: [cluster]
    image: minio/mc:latest
    depends_on:
      minio: {condition: service_healthy}
    entrypoint: ["sh", "-c", "mc alias set s3 http://minio:9000 lgsf \"$$MINIO_SECRET\" && mc mb --ignore-existing s3/lgsf-jobs"]
    environment:
      MINIO_SECRET: ${LGSF_S3_SECRET:-lgsf-secret}

  lgsf-api:
    profiles: [cluster]
    image: lgsf:latest
    build:
      context: .
      dockerfile: deploy/Dockerfile
    restart: unless-stopped
    depends_on:
      postgres: {condition: service_healthy}
      minio-bucket: {condition: service_completed_successfully}
    environment: &cluster-env
      LGSF_API_TOKENS: ${LGSF_API_TOKENS:?set LGSF_API_TOKENS}
      LGSF_DATABASE_URL: postgres://lgsf:${LGSF_DB_PASSWORD:-lgsf}@postgres/lgsf
      LGSF_STORE_URL: s3://lgsf-jobs/prod
      AWS_ENDPOINT_URL: http://minio:9000
      AWS_ALLOW_HTTP: "true"
      AWS_ACCESS_KEY_ID: lgsf
      AWS_SECRET_ACCESS_KEY: ${LGSF_S3_SECRET:-lgsf-secret}
      AWS_REGION: us-east-1
      LGSF_KEEP_RESULTS: ${LGSF_KEEP_RESULTS:-7d}
      LGSF_ROLE: api
    ports:
      - "127.0.0.1:8090:8080"
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/health"]
      interval: 15s
      timeout: 3s
      retries: 3

  lgsf-worker:
    profiles: [cluster]
    image: lgsf:latest
    restart: unless-stopped
    depends_on:
      lgsf-api: {condition: service_started}
    environment:
      <<: *cluster-env
      LGSF_ROLE: worker
      LGSF_WORKERS: ${LGSF_WORKERS:-1}
    # Each worker keeps only scratch files (the fit's input and results) locally.
    tmpfs:
      - /var/lib/lgsf
    stop_grace_period: 45s
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/health"]
      interval: 15s
      timeout: 3s
      retries: 3

volumes:
  lgsf-data:
  lgsf-postgres:
  lgsf-objects:
