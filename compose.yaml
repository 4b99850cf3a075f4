# The system as separate containers, connected through one Zenoh router (no multicast).
# Each service is the same command a user runs by hand (README, "Streaming service"):
#   cp deploy/zenoh/users.example.txt deploy/zenoh/users.txt   # then change the passwords,
#   docker compose up --build                                  # here and in deploy/zenoh/*.json5
# The router is the official Zenoh router with deploy/zenoh/router.json5: every session logs in
# (user/password) and access control lets each role use its own keys only (README, "Security").
# The streamer replays the embedded synthetic performance (written by the "vocabulary" job);
# set STREAM_FILE to a motion file under ./data to stream your own.
services:
  router:
    image: eclipse/zenoh:1.10.2
    command: ["-c", "/zenoh/router.json5"]
    volumes: ["./deploy/zenoh:/zenoh:ro"]
    ports: ["127.0.0.1:7447:7447"]

  vocabulary:
    # Trains the embedded default once and writes a performance the vocabulary has not seen.
    build: .
    entrypoint: ["sh", "-c"]
    command:
      - >-
        test -f /data/vocabulary.vocab || primitives train --out /data/vocabulary.vocab &&
        python -c "from primitives.data.synthetic import perform; from primitives.data.io import write_csv_motion;
        write_csv_motion(perform(seed=101).motion, '/data/performance.csv')"
    volumes: ["./data:/data"]

  service:
    build: .
    command: ["serve", "--status-every", "10"]
    environment:
      PRIMITIVES_VOCAB: /data/vocabulary.vocab
      PRIMITIVES_CONNECT: '["tcp/router:7447"]'
      PRIMITIVES_MULTICAST: "false"
      PRIMITIVES_INSTANCE: service-0
      PRIMITIVES_ROBOT: adonis
      PRIMITIVES_LOG_JSON: "true"
      PRIMITIVES_ZENOH_CONFIG: /zenoh/service.json5
    volumes: ["./data:/data:ro", "./deploy/zenoh:/zenoh:ro"]
    depends_on:
      router: {condition: service_started}
      vocabulary: {condition: service_completed_successfully}

  robot:
    build: .
    command: ["robot", "--robot", "adonis", "--connect", "tcp/router:7447"]
    environment: {ZENOH_CONFIG: /zenoh/robot.json5}
    volumes: ["./deploy/zenoh:/zenoh:ro"]
    depends_on: [router]

  streamer:
    build: .
    entrypoint: ["sh", "-c"]
    command: ["primitives stream ${STREAM_FILE:-/data/performance.csv} --performer alice --loop 100 --connect tcp/router:7447"]
    environment: {ZENOH_CONFIG: /zenoh/performer.json5}
    volumes: ["./data:/data:ro", "./deploy/zenoh:/zenoh:ro"]
    depends_on:
      service: {condition: service_started}
      vocabulary: {condition: service_completed_successfully}

  dashboard:
    # The live browser view (README, "The dashboard"), logged in as a reader: it writes nothing.
    build: .
    command: ["dashboard", "--connect", "tcp/router:7447", "--http", "0.0.0.0:8050"]
    environment: {ZENOH_CONFIG: /zenoh/dashboard.json5}
    volumes: ["./deploy/zenoh:/zenoh:ro"]
    ports: ["127.0.0.1:8050:8050"]
    depends_on: [router]

  watcher:
    build: .
    command: ["watch", "--connect", "tcp/router:7447"]
    environment: {ZENOH_CONFIG: /zenoh/watcher.json5}
    volumes: ["./deploy/zenoh:/zenoh:ro"]
    depends_on: [router]
