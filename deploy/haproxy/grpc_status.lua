-- A gRPC status answered by HAProxy itself (deploy/haproxy/haproxy.cfg): the unknown-model and
-- missing-metadata replies. `http-request return` cannot serve them: it answers before the ~1 MB
-- request has been read and then resets the stream, which gRPC clients report as CANCELLED
-- instead of the status. This service first reads the request — the whole body of a unary call,
-- the first message of a stream (whose client waits for an answer before it sends more) — then
-- sends a Trailers-Only response: HTTP 200, content-type application/grpc, grpc-status and
-- grpc-message in the headers, no body.
--   http-request set-var(txn.grpc_status) int(5)
--   http-request set-var-fmt(txn.grpc_message) "..."   (percent-encoded, as gRPC expects)
--   http-request use-service lua.grpc_status

local function read_exactly(applet, count)
  while count > 0 do
    local chunk = applet:receive(math.min(count, 65536))
    if chunk == nil or chunk == "" then return false end
    count = count - #chunk
  end
  return true
end

core.register_service("grpc_status", "http", function(applet)
  local streaming = applet.path:sub(-6) == "Stream"
  -- gRPC message framing: 1 byte compressed flag, 4 bytes big-endian length, the message.
  local prefix = applet:receive(5)
  if prefix ~= nil and #prefix == 5 then
    local length = string.unpack(">I4", prefix, 2)
    read_exactly(applet, length)
  end
  if not streaming then
    repeat local rest = applet:receive(65536) until rest == nil or rest == ""
  end
  applet:set_status(200)
  applet:add_header("content-type", "application/grpc")
  applet:add_header("content-length", "0")
  applet:add_header("grpc-status", tostring(applet:get_var("txn.grpc_status")))
  applet:add_header("grpc-message", applet:get_var("txn.grpc_message") or "")
  applet:start_response()
end)
