# lgsf job service with a persistent data volume.
#   LGSF_API_TOKENS=change-me docker compose up -d --build
#   curl -H 'Authorization: Bearer change-me' -F file=@scan.ply http://127.0.0.1:8080/jobs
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

volumes:
  lgsf-data:
