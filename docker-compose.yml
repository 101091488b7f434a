# fixedwing-swarm in containers: 12 aircraft (swarm-up-default-12), one vehicle and one
# companion container per aircraft, one ground station. Generated, do not edit:
#   swarm compose
# Start: docker build -t fixedwing-swarm . && docker compose up (key file: README, Docker).
# Aircraft I: MAVLink tcp:127.0.0.1:5760+10*(I-1) and udp 14600+I; ground station
# http://127.0.0.1:8400/ (token: SWARM_GCS_TOKEN, else printed in its log).

x-swarm: &swarm
  image: ${SWARM_IMAGE:-fixedwing-swarm:latest}
  build: .
  restart: unless-stopped
  init: true
  networks: [swarm]

services:
  vehicle-1:
    <<: *swarm
    command: ["python", "-m", "vehicle", "--id", "1", "--lat", "47.0", "--lon", "8.0", "--alt", "0.0", "--heading", "90.0", "--speed", "30.0", "--bind", "0.0.0.0", "--speedup", "${SWARM_SPEEDUP:-1}", "--out", "udp:${SWARM_GCS_UDP:-host.docker.internal:14550}"]
    ports: ["${SWARM_PUBLISH_ADDR:-127.0.0.1}:5760:5760", "${SWARM_PUBLISH_ADDR:-127.0.0.1}:14601:14601/udp"]
    extra_hosts: ["host.docker.internal:host-gateway"]
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "vehicle", "1"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 120s
  vehicle-2:
    <<: *swarm
    command: ["python", "-m", "vehicle", "--id", "2", "--lat", "47.0", "--lon", "8.0", "--alt", "0.0", "--heading", "90.0", "--speed", "30.0", "--bind", "0.0.0.0", "--speedup", "${SWARM_SPEEDUP:-1}", "--out", "udp:${SWARM_GCS_UDP:-host.docker.internal:14550}"]
    ports: ["${SWARM_PUBLISH_ADDR:-127.0.0.1}:5770:5770", "${SWARM_PUBLISH_ADDR:-127.0.0.1}:14602:14602/udp"]
    extra_hosts: ["host.docker.internal:host-gateway"]
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "vehicle", "2"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 120s
  vehicle-3:
    <<: *swarm
    command: ["python", "-m", "vehicle", "--id", "3", "--lat", "47.0", "--lon", "8.0", "--alt", "0.0", "--heading", "90.0", "--speed", "30.0", "--bind", "0.0.0.0", "--speedup", "${SWARM_SPEEDUP:-1}", "--out", "udp:${SWARM_GCS_UDP:-host.docker.internal:14550}"]
    ports: ["${SWARM_PUBLISH_ADDR:-127.0.0.1}:5780:5780", "${SWARM_PUBLISH_ADDR:-127.0.0.1}:14603:14603/udp"]
    extra_hosts: ["host.docker.internal:host-gateway"]
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "vehicle", "3"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 120s
  vehicle-4:
    <<: *swarm
    command: ["python", "-m", "vehicle", "--id", "4", "--lat", "47.0", "--lon", "8.0", "--alt", "0.0", "--heading", "90.0", "--speed", "30.0", "--bind", "0.0.0.0", "--speedup", "${SWARM_SPEEDUP:-1}", "--out", "udp:${SWARM_GCS_UDP:-host.docker.internal:14550}"]
    ports: ["${SWARM_PUBLISH_ADDR:-127.0.0.1}:5790:5790", "${SWARM_PUBLISH_ADDR:-127.0.0.1}:14604:14604/udp"]
    extra_hosts: ["host.docker.internal:host-gateway"]
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "vehicle", "4"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 120s
  vehicle-5:
    <<: *swarm
    command: ["python", "-m", "vehicle", "--id", "5", "--lat", "47.0", "--lon", "8.0", "--alt", "0.0", "--heading", "90.0", "--speed", "30.0", "--bind", "0.0.0.0", "--speedup", "${SWARM_SPEEDUP:-1}", "--out", "udp:${SWARM_GCS_UDP:-host.docker.internal:14550}"]
    ports: ["${SWARM_PUBLISH_ADDR:-127.0.0.1}:5800:5800", "${SWARM_PUBLISH_ADDR:-127.0.0.1}:14605:14605/udp"]
    extra_hosts: ["host.docker.internal:host-gateway"]
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "vehicle", "5"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 120s
  vehicle-6:
    <<: *swarm
    command: ["python", "-m", "vehicle", "--id", "6", "--lat", "47.0", "--lon", "8.0", "--alt", "0.0", "--heading", "90.0", "--speed", "30.0", "--bind", "0.0.0.0", "--speedup", "${SWARM_SPEEDUP:-1}", "--out", "udp:${SWARM_GCS_UDP:-host.docker.internal:14550}"]
    ports: ["${SWARM_PUBLISH_ADDR:-127.0.0.1}:5810:5810", "${SWARM_PUBLISH_ADDR:-127.0.0.1}:14606:14606/udp"]
    extra_hosts: ["host.docker.internal:host-gateway"]
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "vehicle", "6"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 120s
  vehicle-7:
    <<: *swarm
    command: ["python", "-m", "vehicle", "--id", "7", "--lat", "47.0", "--lon", "8.0", "--alt", "0.0", "--heading", "90.0", "--speed", "30.0", "--bind", "0.0.0.0", "--speedup", "${SWARM_SPEEDUP:-1}", "--out", "udp:${SWARM_GCS_UDP:-host.docker.internal:14550}"]
    ports: ["${SWARM_PUBLISH_ADDR:-127.0.0.1}:5820:5820", "${SWARM_PUBLISH_ADDR:-127.0.0.1}:14607:14607/udp"]
    extra_hosts: ["host.docker.internal:host-gateway"]
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "vehicle", "7"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 120s
  vehicle-8:
    <<: *swarm
    command: ["python", "-m", "vehicle", "--id", "8", "--lat", "47.0", "--lon", "8.0", "--alt", "0.0", "--heading", "90.0", "--speed", "30.0", "--bind", "0.0.0.0", "--speedup", "${SWARM_SPEEDUP:-1}", "--out", "udp:${SWARM_GCS_UDP:-host.docker.internal:14550}"]
    ports: ["${SWARM_PUBLISH_ADDR:-127.0.0.1}:5830:5830", "${SWARM_PUBLISH_ADDR:-127.0.0.1}:14608:14608/udp"]
    extra_hosts: ["host.docker.internal:host-gateway"]
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "vehicle", "8"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 120s
  vehicle-9:
    <<: *swarm
    command: ["python", "-m", "vehicle", "--id", "9", "--lat", "47.0", "--lon", "8.0", "--alt", "0.0", "--heading", "90.0", "--speed", "30.0", "--bind", "0.0.0.0", "--speedup", "${SWARM_SPEEDUP:-1}", "--out", "udp:${SWARM_GCS_UDP:-host.docker.internal:14550}"]
    ports: ["${SWARM_PUBLISH_ADDR:-127.0.0.1}:5840:5840", "${SWARM_PUBLISH_ADDR:-127.0.0.1}:14609:14609/udp"]
    extra_hosts: ["host.docker.internal:host-gateway"]
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "vehicle", "9"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 120s
  vehicle-10:
    <<: *swarm
    command: ["python", "-m", "vehicle", "--id", "10", "--lat", "47.0", "--lon", "8.0", "--alt", "0.0", "--heading", "90.0", "--speed", "30.0", "--bind", "0.0.0.0", "--speedup", "${SWARM_SPEEDUP:-1}", "--out", "udp:${SWARM_GCS_UDP:-host.docker.internal:14550}"]
    ports: ["${SWARM_PUBLISH_ADDR:-127.0.0.1}:5850:5850", "${SWARM_PUBLISH_ADDR:-127.0.0.1}:14610:14610/udp"]
    extra_hosts: ["host.docker.internal:host-gateway"]
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "vehicle", "10"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 120s
  vehicle-11:
    <<: *swarm
    command: ["python", "-m", "vehicle", "--id", "11", "--lat", "47.0", "--lon", "8.0", "--alt", "0.0", "--heading", "90.0", "--speed", "30.0", "--bind", "0.0.0.0", "--speedup", "${SWARM_SPEEDUP:-1}", "--out", "udp:${SWARM_GCS_UDP:-host.docker.internal:14550}"]
    ports: ["${SWARM_PUBLISH_ADDR:-127.0.0.1}:5860:5860", "${SWARM_PUBLISH_ADDR:-127.0.0.1}:14611:14611/udp"]
    extra_hosts: ["host.docker.internal:host-gateway"]
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "vehicle", "11"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 120s
  vehicle-12:
    <<: *swarm
    command: ["python", "-m", "vehicle", "--id", "12", "--lat", "47.0", "--lon", "8.0", "--alt", "0.0", "--heading", "90.0", "--speed", "30.0", "--bind", "0.0.0.0", "--speedup", "${SWARM_SPEEDUP:-1}", "--out", "udp:${SWARM_GCS_UDP:-host.docker.internal:14550}"]
    ports: ["${SWARM_PUBLISH_ADDR:-127.0.0.1}:5870:5870", "${SWARM_PUBLISH_ADDR:-127.0.0.1}:14612:14612/udp"]
    extra_hosts: ["host.docker.internal:host-gateway"]
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "vehicle", "12"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 120s
  companion-1:
    <<: *swarm
    command: ["python", "-m", "companion", "--id", "1", "--origin", "47.0,8.0", "--altitude", "300.0", "--speed", "30.0", "--turn-radius", "300.0", "--max-turn", "90.0", "--bus-port", "47474", "--vehicle", "vehicle-1:5760", "--broadcast", "255.255.255.255", "--speedup", "${SWARM_SPEEDUP:-1}", "--epoch", "${SWARM_EPOCH:-0}", "--key-file", "/run/secrets/swarm_key"]
    secrets: [swarm_key]
    depends_on:
      vehicle-1: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "companion", "1", "--bus-port", "47474", "--broadcast", "255.255.255.255", "--key-file", "/run/secrets/swarm_key"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 60s
  companion-2:
    <<: *swarm
    command: ["python", "-m", "companion", "--id", "2", "--origin", "47.0,8.0", "--altitude", "300.0", "--speed", "30.0", "--turn-radius", "300.0", "--max-turn", "90.0", "--bus-port", "47474", "--vehicle", "vehicle-2:5770", "--broadcast", "255.255.255.255", "--speedup", "${SWARM_SPEEDUP:-1}", "--epoch", "${SWARM_EPOCH:-0}", "--key-file", "/run/secrets/swarm_key"]
    secrets: [swarm_key]
    depends_on:
      vehicle-2: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "companion", "2", "--bus-port", "47474", "--broadcast", "255.255.255.255", "--key-file", "/run/secrets/swarm_key"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 60s
  companion-3:
    <<: *swarm
    command: ["python", "-m", "companion", "--id", "3", "--origin", "47.0,8.0", "--altitude", "300.0", "--speed", "30.0", "--turn-radius", "300.0", "--max-turn", "90.0", "--bus-port", "47474", "--vehicle", "vehicle-3:5780", "--broadcast", "255.255.255.255", "--speedup", "${SWARM_SPEEDUP:-1}", "--epoch", "${SWARM_EPOCH:-0}", "--key-file", "/run/secrets/swarm_key"]
    secrets: [swarm_key]
    depends_on:
      vehicle-3: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "companion", "3", "--bus-port", "47474", "--broadcast", "255.255.255.255", "--key-file", "/run/secrets/swarm_key"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 60s
  companion-4:
    <<: *swarm
    command: ["python", "-m", "companion", "--id", "4", "--origin", "47.0,8.0", "--altitude", "300.0", "--speed", "30.0", "--turn-radius", "300.0", "--max-turn", "90.0", "--bus-port", "47474", "--vehicle", "vehicle-4:5790", "--broadcast", "255.255.255.255", "--speedup", "${SWARM_SPEEDUP:-1}", "--epoch", "${SWARM_EPOCH:-0}", "--key-file", "/run/secrets/swarm_key"]
    secrets: [swarm_key]
    depends_on:
      vehicle-4: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "companion", "4", "--bus-port", "47474", "--broadcast", "255.255.255.255", "--key-file", "/run/secrets/swarm_key"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 60s
  companion-5:
    <<: *swarm
    command: ["python", "-m", "companion", "--id", "5", "--origin", "47.0,8.0", "--altitude", "300.0", "--speed", "30.0", "--turn-radius", "300.0", "--max-turn", "90.0", "--bus-port", "47474", "--vehicle", "vehicle-5:5800", "--broadcast", "255.255.255.255", "--speedup", "${SWARM_SPEEDUP:-1}", "--epoch", "${SWARM_EPOCH:-0}", "--key-file", "/run/secrets/swarm_key"]
    secrets: [swarm_key]
    depends_on:
      vehicle-5: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "companion", "5", "--bus-port", "47474", "--broadcast", "255.255.255.255", "--key-file", "/run/secrets/swarm_key"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 60s
  companion-6:
    <<: *swarm
    command: ["python", "-m", "companion", "--id", "6", "--origin", "47.0,8.0", "--altitude", "300.0", "--speed", "30.0", "--turn-radius", "300.0", "--max-turn", "90.0", "--bus-port", "47474", "--vehicle", "vehicle-6:5810", "--broadcast", "255.255.255.255", "--speedup", "${SWARM_SPEEDUP:-1}", "--epoch", "${SWARM_EPOCH:-0}", "--key-file", "/run/secrets/swarm_key"]
    secrets: [swarm_key]
    depends_on:
      vehicle-6: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "companion", "6", "--bus-port", "47474", "--broadcast", "255.255.255.255", "--key-file", "/run/secrets/swarm_key"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 60s
  companion-7:
    <<: *swarm
    command: ["python", "-m", "companion", "--id", "7", "--origin", "47.0,8.0", "--altitude", "300.0", "--speed", "30.0", "--turn-radius", "300.0", "--max-turn", "90.0", "--bus-port", "47474", "--vehicle", "vehicle-7:5820", "--broadcast", "255.255.255.255", "--speedup", "${SWARM_SPEEDUP:-1}", "--epoch", "${SWARM_EPOCH:-0}", "--key-file", "/run/secrets/swarm_key"]
    secrets: [swarm_key]
    depends_on:
      vehicle-7: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "companion", "7", "--bus-port", "47474", "--broadcast", "255.255.255.255", "--key-file", "/run/secrets/swarm_key"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 60s
  companion-8:
    <<: *swarm
    command: ["python", "-m", "companion", "--id", "8", "--origin", "47.0,8.0", "--altitude", "300.0", "--speed", "30.0", "--turn-radius", "300.0", "--max-turn", "90.0", "--bus-port", "47474", "--vehicle", "vehicle-8:5830", "--broadcast", "255.255.255.255", "--speedup", "${SWARM_SPEEDUP:-1}", "--epoch", "${SWARM_EPOCH:-0}", "--key-file", "/run/secrets/swarm_key"]
    secrets: [swarm_key]
    depends_on:
      vehicle-8: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "companion", "8", "--bus-port", "47474", "--broadcast", "255.255.255.255", "--key-file", "/run/secrets/swarm_key"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 60s
  companion-9:
    <<: *swarm
    command: ["python", "-m", "companion", "--id", "9", "--origin", "47.0,8.0", "--altitude", "300.0", "--speed", "30.0", "--turn-radius", "300.0", "--max-turn", "90.0", "--bus-port", "47474", "--vehicle", "vehicle-9:5840", "--broadcast", "255.255.255.255", "--speedup", "${SWARM_SPEEDUP:-1}", "--epoch", "${SWARM_EPOCH:-0}", "--key-file", "/run/secrets/swarm_key"]
    secrets: [swarm_key]
    depends_on:
      vehicle-9: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "companion", "9", "--bus-port", "47474", "--broadcast", "255.255.255.255", "--key-file", "/run/secrets/swarm_key"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 60s
  companion-10:
    <<: *swarm
    command: ["python", "-m", "companion", "--id", "10", "--origin", "47.0,8.0", "--altitude", "300.0", "--speed", "30.0", "--turn-radius", "300.0", "--max-turn", "90.0", "--bus-port", "47474", "--vehicle", "vehicle-10:5850", "--broadcast", "255.255.255.255", "--speedup", "${SWARM_SPEEDUP:-1}", "--epoch", "${SWARM_EPOCH:-0}", "--key-file", "/run/secrets/swarm_key"]
    secrets: [swarm_key]
    depends_on:
      vehicle-10: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "companion", "10", "--bus-port", "47474", "--broadcast", "255.255.255.255", "--key-file", "/run/secrets/swarm_key"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 60s
  companion-11:
    <<: *swarm
    command: ["python", "-m", "companion", "--id", "11", "--origin", "47.0,8.0", "--altitude", "300.0", "--speed", "30.0", "--turn-radius", "300.0", "--max-turn", "90.0", "--bus-port", "47474", "--vehicle", "vehicle-11:5860", "--broadcast", "255.255.255.255", "--speedup", "${SWARM_SPEEDUP:-1}", "--epoch", "${SWARM_EPOCH:-0}", "--key-file", "/run/secrets/swarm_key"]
    secrets: [swarm_key]
    depends_on:
      vehicle-11: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "companion", "11", "--bus-port", "47474", "--broadcast", "255.255.255.255", "--key-file", "/run/secrets/swarm_key"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 60s
  companion-12:
    <<: *swarm
    command: ["python", "-m", "companion", "--id", "12", "--origin", "47.0,8.0", "--altitude", "300.0", "--speed", "30.0", "--turn-radius", "300.0", "--max-turn", "90.0", "--bus-port", "47474", "--vehicle", "vehicle-12:5870", "--broadcast", "255.255.255.255", "--speedup", "${SWARM_SPEEDUP:-1}", "--epoch", "${SWARM_EPOCH:-0}", "--key-file", "/run/secrets/swarm_key"]
    secrets: [swarm_key]
    depends_on:
      vehicle-12: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "companion", "12", "--bus-port", "47474", "--broadcast", "255.255.255.255", "--key-file", "/run/secrets/swarm_key"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 60s
  gcs:
    <<: *swarm
    command: ["python", "-m", "gcs", "--port", "8400", "--aircraft", "1:vehicle-1:5760,2:vehicle-2:5770,3:vehicle-3:5780,4:vehicle-4:5790,5:vehicle-5:5800,6:vehicle-6:5810,7:vehicle-7:5820,8:vehicle-8:5830,9:vehicle-9:5840,10:vehicle-10:5850,11:vehicle-11:5860,12:vehicle-12:5870", "--data-dir", "/data", "--origin", "47.0,8.0,0.0", "--swarm-bus-port", "47474", "--host", "0.0.0.0", "--swarm-bus-broadcast", "255.255.255.255", "--speedup", "${SWARM_SPEEDUP:-1}", "--epoch", "${SWARM_EPOCH:-0}", "--key-file", "/run/secrets/swarm_key", "--autostart", "default"]
    ports: ["${SWARM_PUBLISH_ADDR:-127.0.0.1}:8400:8400"]
    environment: {SWARM_GCS_TOKEN: "${SWARM_GCS_TOKEN:-}"}
    volumes: ["gcs-data:/data"]
    secrets: [swarm_key]
    depends_on:
      companion-1: {condition: service_healthy}
      companion-2: {condition: service_healthy}
      companion-3: {condition: service_healthy}
      companion-4: {condition: service_healthy}
      companion-5: {condition: service_healthy}
      companion-6: {condition: service_healthy}
      companion-7: {condition: service_healthy}
      companion-8: {condition: service_healthy}
      companion-9: {condition: service_healthy}
      companion-10: {condition: service_healthy}
      companion-11: {condition: service_healthy}
      companion-12: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-m", "swarm.healthcheck", "gcs", "--port", "8400"]
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 30s

secrets:
  swarm_key:
    file: ${SWARM_KEY_FILE:-./.swarm/key}

volumes:
  gcs-data:

networks:
  swarm:
