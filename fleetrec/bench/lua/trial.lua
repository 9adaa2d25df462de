-- wrk script: robots doing trials. Thread t of T asks /recommend for the rooms of its own share
-- of bench-0 .. bench-(N-1) in turn and reports every decision it gets back, so that with one
-- connection per room each room has one robot (one decision at a time), as in a fleet; done()
-- prints one JSON line.
-- Environment: FLEETREC_TOKEN (a robot token of those rooms), FLEETREC_ROOMS (N),
-- FLEETREC_THREADS (T, wrk's -t),
-- FLEETREC_MODE ("trial" or "echo"), FLEETREC_NEXT ("1": each report asks for the room's next
-- decision and the thread reports that one next, one request per trial; "0": /recommend then
-- /report, two requests per trial, as a client that ignores "next"); FLEETREC_ACKED, if set: each
-- thread appends the decision id of every report acknowledged (201) to FLEETREC_ACKED-<thread>.
local token = os.getenv("FLEETREC_TOKEN") or ""
local rooms = tonumber(os.getenv("FLEETREC_ROOMS") or "1")
local nthreads = tonumber(os.getenv("FLEETREC_THREADS") or "1")
local share = math.max(1, math.ceil(rooms / nthreads))
local mode = os.getenv("FLEETREC_MODE") or "trial"
local use_next = (os.getenv("FLEETREC_NEXT") or "1") == "1"
local ask = use_next and ', "next": true}' or '}'
local headers = {["Content-Type"] = "application/json", ["Authorization"] = "Bearer " .. token}
local queue = {}
local n = 0
local threads = {}
local acked_prefix = os.getenv("FLEETREC_ACKED")
local acked_file = nil

function setup(thread)
  table.insert(threads, thread)
  thread:set("tid", #threads - 1)
end

function init(args)
  errors = 0
  trials = 0
end

request = function()
  if mode == "echo" then
    return wrk.format("POST", "/echo", headers, '{"room_id": "bench-0", "coverage": 0.5}')
  end
  if #queue > 0 then
    local d = table.remove(queue, 1)
    return wrk.format("POST", "/report", headers,
      '{"decision_id": "' .. d .. '", "coverage": ' .. string.format("%.4f", math.random()) .. ask)
  end
  local room = ((tid or 0) * share + n % share) % rooms
  n = n + 1
  return wrk.format("POST", "/recommend", headers, '{"room_id": "bench-' .. room .. '"}')
end

response = function(status, hdrs, body)
  if status >= 400 then
    errors = errors + 1
    return
  end
  if mode == "trial" then
    if body:find('"trial_id"', 1, true) then
      if status == 201 then
        trials = trials + 1
        if acked_prefix then
          acked_file = acked_file or io.open(acked_prefix .. "-" .. (tid or 0), "a")
          acked_file:write((body:match('"decision_id":"([^"]+)"') or "?") .. "\n")
          acked_file:flush()
        end
      end
      local d = body:match('"next":{"decision_id":"([^"]+)"')
      if d then table.insert(queue, d) end
    elseif body:find('"strategy"', 1, true) then
      local d = body:match('"decision_id":"([^"]+)"')
      if d then table.insert(queue, d) end
    end
  end
end

done = function(summary, latency, requests)
  local errs, tr = 0, 0
  for _, t in ipairs(threads) do
    errs = errs + (t:get("errors") or 0)
    tr = tr + (t:get("trials") or 0)
  end
  local secs = summary.duration / 1e6
  io.write(string.format(
    '{"requests": %d, "trials": %d, "errors": %d, "socket_errors": %d, "seconds": %.3f, ' ..
    '"rps": %.1f, "trials_per_s": %.1f, "p50_ms": %.3f, "p99_ms": %.3f}\n',
    summary.requests, tr, errs + summary.errors.status,
    summary.errors.connect + summary.errors.read + summary.errors.write + summary.errors.timeout,
    secs, summary.requests / secs, tr / secs, latency:percentile(50) / 1000,
    latency:percentile(99) / 1000))
end
