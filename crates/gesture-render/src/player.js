  const camera = { yaw: 0, pitch: 0.15, zoom: 1 };
  function resetCamera() { camera.yaw = 0; camera.pitch = 0.15; camera.zoom = 1; }

  // Clock: the audio's when it plays, performance.now() otherwise (no audio, or the browser
  // refused to play it), re-based whenever playback starts, stops or seeks.
  let audio = null;
  if (data.audio) {
    audio = new Audio();
    audio.preload = "auto";
    audio.src = data.audio;
    audio.addEventListener("error", function () { audio = null; });
  }
  const clock = { playing: false, base: 0, since: 0, speed: 1, audioOk: false };
  function now() { return performance.now() / 1000; }
  function audioDriving() {
    return clock.playing && clock.audioOk && audio !== null && !audio.paused &&
      audio.readyState >= 2;
  }
  function currentTime() {
    let t;
    if (audioDriving()) {
      t = audio.currentTime - data.start;
    } else if (clock.playing) {
      t = clock.base + (now() - clock.since) * clock.speed;
    } else {
      t = clock.base;
    }
    return Math.min(Math.max(t, 0), duration);
  }
  function rebase(t) { clock.base = t; clock.since = now(); }
  function play() {
    if (clock.playing) { return; }
    let t = currentTime();
    if (t >= duration - 1e-6) { t = 0; }
    rebase(t);
    clock.playing = true;
    clock.audioOk = false;
    playButton.textContent = "Pause";
    if (audio) {
      try {
        audio.currentTime = t + data.start;
        audio.playbackRate = clock.speed;
        const started = audio.play();
        const ok = function () {
          if (clock.playing) { clock.audioOk = true; } else { audio.pause(); }
        };
        if (started && started.then) {
          started.then(ok, function () { clock.audioOk = false; });
        } else { ok(); }
      } catch (e) { clock.audioOk = false; }
    }
  }
  function pause() {
    const t = currentTime();
    clock.playing = false;
    clock.audioOk = false;
    rebase(t);
    if (audio) { audio.pause(); }
    playButton.textContent = "Play";
  }
  function seek(t) {
    t = Math.min(Math.max(Number(t) || 0, 0), duration);
    rebase(t);
    if (audio) {
      try { audio.currentTime = t + data.start; } catch (e) { /* not loaded yet */ }
    }
    draw();
  }
  function setSpeed(s) {
    const t = currentTime();
    clock.speed = s;
    rebase(t);
    if (audio) { audio.playbackRate = s; }
  }

  playButton.addEventListener("click", function () { if (clock.playing) { pause(); } else { play(); } });
  scrub.addEventListener("input", function () { seek(scrub.value); });
  speedSelect.addEventListener("change", function () { setSpeed(Number(speedSelect.value)); });
  document.getElementById("reset").addEventListener("click", function () { resetCamera(); draw(); });
  if (audio) {
    audio.addEventListener("pause", function () {
      // Audio ran out or was stopped by the browser: the performance clock takes over.
      if (clock.playing && clock.audioOk) {
        clock.audioOk = false;
        rebase(Math.min(audio.currentTime - data.start, duration));
      }
    });
  }

  // Orbit by dragging, zoom with the wheel.
  let drag = null;
  canvas.addEventListener("pointerdown", function (e) {
    drag = { x: e.clientX, y: e.clientY, yaw: camera.yaw, pitch: camera.pitch };
    canvas.setPointerCapture(e.pointerId);
    canvas.classList.add("dragging");
  });
  canvas.addEventListener("pointermove", function (e) {
    if (!drag) { return; }
    camera.yaw = drag.yaw + (e.clientX - drag.x) * 0.01;
    camera.pitch = Math.max(-1.5, Math.min(1.5, drag.pitch + (e.clientY - drag.y) * 0.01));
    draw();
  });
  function endDrag() { drag = null; canvas.classList.remove("dragging"); }
  canvas.addEventListener("pointerup", endDrag);
  canvas.addEventListener("pointercancel", endDrag);
  canvas.addEventListener("wheel", function (e) {
    e.preventDefault();
    camera.zoom = Math.max(0.2, Math.min(8, camera.zoom * Math.exp(-e.deltaY * 0.001)));
    draw();
  }, { passive: false });
