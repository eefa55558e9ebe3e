// a click on a header sorts its table by that column (numbers numerically, empty cells last)
document.querySelectorAll('table.sortable').forEach(function(t){
  t.querySelectorAll('th').forEach(function(th,i){th.addEventListener('click',function(){
    var asc=!th.classList.contains('asc');
    t.querySelectorAll('th').forEach(function(h){h.classList.remove('asc','desc')});
    th.classList.add(asc?'asc':'desc');
    var body=t.tBodies[0],rows=Array.prototype.slice.call(body.rows);
    function key(r){var c=r.cells[i];var s=c?(c.getAttribute('data-v')||c.textContent).trim():'';
      var n=parseFloat(s);return (s!==''&&!isNaN(n)&&isFinite(s))?n:s}
    rows.sort(function(a,b){var x=key(a),y=key(b);
      if(x===''&&y!=='')return 1;if(y===''&&x!=='')return -1;
      var c=(typeof x==='number'&&typeof y==='number')?x-y:String(x).localeCompare(String(y));
      return asc?c:-c});
    rows.forEach(function(r){body.appendChild(r)});
  })})
});
