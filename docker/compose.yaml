# Two citypose replicas behind nginx (least-connections), as a load test would deploy them.
#   docker compose -f docker/compose.yaml up --build
# Put your own map pack in ./maps and point CITYPOSE_MAP at it to serve a real city.
services:
  citypose:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    command: ["--map", "${CITYPOSE_MAP:-/srv/citypose/map.citypack}", "--workers", "2"]
    volumes:
      - ./maps:/maps:ro
    deploy:
      replicas: 2
    stop_grace_period: 30s  # the server drains in-flight requests on SIGTERM
  lb:
    image: nginx:1.22
    volumes:
      - ./nginx.conf:/etc/nginx/nginx.conf:ro
    ports:
      - "8080:8080"
    depends_on:
      - citypose
