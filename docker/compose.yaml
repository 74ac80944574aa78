# The cell as four containers on a private network with fixed addresses, so that the gateway's
# per-block write allowlists (service .2, PLC .3) work as on loopback. Same commands as `spader cell`.
name: spader-cell

x-image: &image
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: spader-cell:0.1

networks:
  cell:
    ipam:
      config:
        - subnet: 172.28.0.0/24

services:
  gateway:
    <<: *image
    command: ["gateway", "--port", "5020"]
    environment:
      SPADER_GATEWAY_HOST: "0.0.0.0"
      SPADER_GATEWAY_SERVICE_PEERS: '["172.28.0.2"]'
      SPADER_GATEWAY_PLC_PEERS: '["172.28.0.3"]'
    networks:
      cell: {ipv4_address: 172.28.0.10}
    ports: ["5020:5020"]
    healthcheck:
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 5020), 1)"]
      interval: 5s
      retries: 5

  plc:
    <<: *image
    command: ["plc", "--gateway-port", "5020", "--scenario", "fig17"]
    environment:
      SPADER_PLC_GATEWAY_HOST: "172.28.0.10"
      SPADER_PLC_SOURCE_ADDRESS: "172.28.0.3"
    networks:
      cell: {ipv4_address: 172.28.0.3}
    depends_on:
      gateway: {condition: service_healthy}

  serve:
    <<: *image
    command: ["serve", "--port", "8000", "--gateway-port", "5020"]
    environment:
      SPADER_HOST: "0.0.0.0"
      SPADER_GATEWAY_HOST: "172.28.0.10"
      SPADER_SOURCE_ADDRESS: "172.28.0.2"
    networks:
      cell: {ipv4_address: 172.28.0.2}
    ports: ["8000:8000"]
    depends_on:
      gateway: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import httpx; httpx.get('http://127.0.0.1:8000/healthz').raise_for_status()"]
      interval: 5s
      retries: 5

  human:
    <<: *image
    command: ["human", "--url", "http://172.28.0.2:8000", "--scenario", "fig17"]
    networks:
      cell: {ipv4_address: 172.28.0.4}
    depends_on:
      serve: {condition: service_healthy}
